# scripts/figures.py on a real table (Debian's python3-matplotlib): what each figure drew.
add_test(NAME Figures.SeedFiguresFromTheQuickDemoTable
         COMMAND ${CMAKE_CURRENT_LIST_DIR}/figures_test.sh $<TARGET_FILE:grainsweep> ${PROJECT_SOURCE_DIR})
set_tests_properties(Figures.SeedFiguresFromTheQuickDemoTable PROPERTIES LABELS e2e TIMEOUT 600)
# `grainsweep figures` from a database and from a server, and its refusals (grainsweep-fake).
gs_add_gtest(NAME figures_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/figures_e2e_test.cpp
             LIBS gs_api PkgConfig::HTTPLIB SQLite::SQLite3 LABEL e2e TIMEOUT 900)
target_compile_definitions(figures_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>"
                           GRAINSWEEP_FAKE_BIN="$<TARGET_FILE:grainsweep-fake>")
add_dependencies(figures_e2e_test grainsweep grainsweep-fake)
