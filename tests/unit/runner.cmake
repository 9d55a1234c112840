gs_add_gtest(NAME runner_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/runner_test.cpp
             LIBS gs_runner LABEL unit TIMEOUT 900)
gs_add_gtest(NAME job_physics_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/job_physics_test.cpp
             LIBS gs_runner LABEL physics TIMEOUT 2400)
