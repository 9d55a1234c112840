# The fault suite (label faults): kill -9 of serve and run, damaged files and database pages, a
# full disk, against the shipped grainsweep and the engine. Run on its own:
#   ctest --test-dir build/release -L faults
gs_add_gtest(NAME faults_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/faults_test.cpp
             LIBS gs_api PkgConfig::HTTPLIB SQLite::SQLite3 LABEL faults TIMEOUT 1800)
target_compile_definitions(faults_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>"
                           GRAINSWEEP_FAKE_BIN="$<TARGET_FILE:grainsweep-fake>")
add_dependencies(faults_test grainsweep)
