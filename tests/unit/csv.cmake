# The CSV reader of `grainsweep fit` against hostile tables (its fuzz target's regressions).
gs_add_gtest(NAME csv_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/csv_test.cpp LIBS gs_fit LABEL unit)
