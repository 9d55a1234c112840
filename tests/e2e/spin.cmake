# The spin bound at job level on a real `grainsweep serve` (label e2e: release test preset only).
# Only the real engine runs here: e2e_common.h's fake binary names grainsweep too.
gs_add_gtest(NAME spin_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/spin_e2e_test.cpp
             LIBS gs_api gs_runner PkgConfig::HTTPLIB SQLite::SQLite3 LABEL e2e TIMEOUT 300)
target_compile_definitions(spin_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>"
                           GRAINSWEEP_FAKE_BIN="$<TARGET_FILE:grainsweep>")
add_dependencies(spin_e2e_test grainsweep)
