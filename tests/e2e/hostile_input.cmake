# Hostile spec files and tables against the real binary: exit 2, a message, nothing written.
gs_add_gtest(NAME hostile_input_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/hostile_input_e2e_test.cpp
             LABEL e2e TIMEOUT 300)
target_compile_definitions(hostile_input_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>")
add_dependencies(hostile_input_e2e_test grainsweep)
