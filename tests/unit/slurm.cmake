# The Slurm commands and their answers, without a cluster (the real one: tests/e2e/slurm.cmake).
gs_add_gtest(NAME slurm_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/slurm_test.cpp LIBS gs_slurm
             LABEL unit)
