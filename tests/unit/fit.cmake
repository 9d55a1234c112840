# The fit module: collapse quality, exponents and their errors, G'_res, CSV tables.
gs_add_gtest(NAME fit_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/fit_test.cpp LIBS gs_fit LABEL unit)
target_compile_definitions(fit_test PRIVATE GS_FIT_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data/fit")
# 20 noise realisations per exponent: slower, so release only.
gs_add_gtest(NAME fit_calibration_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/fit_calibration_test.cpp
             LIBS gs_fit LABEL physics)
# Adaptive amplitudes on synthetic master curves (many refits: release only).
gs_add_gtest(NAME refine_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/refine_test.cpp LIBS gs_fit
             LABEL physics)
