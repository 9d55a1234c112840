# End-to-end tests of a rogue pilot with the token against a real `grainsweep serve`, and of
# `grainsweep worker` against a fake daemon (label e2e: release test preset only).
gs_add_gtest(NAME hostile_worker_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/hostile_worker_e2e_test.cpp
             LIBS gs_api gs_spec LABEL e2e TIMEOUT 300)
target_compile_definitions(hostile_worker_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>")
add_dependencies(hostile_worker_e2e_test grainsweep)
