gs_add_gtest(NAME export_packing_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/export_packing_e2e_test.cpp
             LIBS gs_runner gs_store LABEL e2e)
target_compile_definitions(export_packing_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>")
add_dependencies(export_packing_e2e_test grainsweep)
