# scripts/figures.py on a real table (Debian's python3-matplotlib).
add_test(NAME Figures.SeedFiguresFromTheQuickDemoTable
         COMMAND ${CMAKE_CURRENT_LIST_DIR}/figures_test.sh $<TARGET_FILE:grainsweep> ${PROJECT_SOURCE_DIR})
set_tests_properties(Figures.SeedFiguresFromTheQuickDemoTable PROPERTIES LABELS e2e TIMEOUT 300)
