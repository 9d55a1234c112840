# The command line as a user meets it: export, extend, messages, confirmations, read-only
# commands (grainsweep-fake for campaigns, grainsweep for the engine's own commands).
gs_add_gtest(NAME cli_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/cli_e2e_test.cpp
             LIBS gs_api PkgConfig::HTTPLIB SQLite::SQLite3 LABEL e2e TIMEOUT 600)
target_compile_definitions(cli_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>"
                           GRAINSWEEP_FAKE_BIN="$<TARGET_FILE:grainsweep-fake>"
                           GS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(cli_e2e_test grainsweep grainsweep-fake)
