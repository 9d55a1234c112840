# End-to-end tests against a real grainsweep process (label e2e: release test preset only).
# Tests that need many quick jobs run grainsweep-fake (the same command line with the fake
# runner); the others run the shipped grainsweep.
gs_add_gtest(NAME e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/e2e_test.cpp
             LIBS gs_api PkgConfig::HTTPLIB SQLite::SQLite3 LABEL e2e TIMEOUT 1200)
target_compile_definitions(e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>"
                           GRAINSWEEP_FAKE_BIN="$<TARGET_FILE:grainsweep-fake>")
add_dependencies(e2e_test grainsweep grainsweep-fake)
