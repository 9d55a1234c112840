# End-to-end tests of `grainsweep serve` against hostile clients and unwritable databases
# (label e2e: release test preset only).
gs_add_gtest(NAME hostile_clients_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/hostile_clients_e2e_test.cpp
             LIBS gs_api SQLite::SQLite3 LABEL e2e TIMEOUT 600)
target_compile_definitions(hostile_clients_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>")
add_dependencies(hostile_clients_e2e_test grainsweep)
if(TARGET gs_runner)
  target_compile_definitions(hostile_clients_e2e_test PRIVATE GS_E2E_HAVE_RUNNER=1)
endif()
