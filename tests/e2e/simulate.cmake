gs_add_gtest(NAME simulate_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/simulate_e2e_test.cpp
             LIBS dem_io LABEL e2e TIMEOUT 1200)
target_compile_definitions(simulate_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>")
add_dependencies(simulate_e2e_test grainsweep)
