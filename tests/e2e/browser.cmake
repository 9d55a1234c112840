# The status page (web/index.html) driven by headless Chromium against a real `grainsweep serve`
# command line with the fake runner (grainsweep-fake). Skips when /usr/bin/chromium is absent
# (scripts/setup.sh installs it).
gs_add_gtest(NAME browser_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/browser_e2e_test.cpp
             LIBS PkgConfig::HTTPLIB nlohmann_json::nlohmann_json LABEL e2e TIMEOUT 300)
target_compile_definitions(browser_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep-fake>"
                           GS_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
add_dependencies(browser_e2e_test grainsweep-fake)
