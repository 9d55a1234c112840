gs_add_gtest(NAME plan_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/plan_test.cpp
             LIBS gs_plan LABEL unit)
gs_add_gtest(NAME discard_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/discard_test.cpp
             LIBS gs_service LABEL unit)
