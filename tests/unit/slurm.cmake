# The Slurm commands and their answers, without a cluster (the real one: tests/e2e/slurm.cmake).
gs_add_gtest(NAME slurm_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/slurm_test.cpp LIBS gs_slurm
             LABEL unit)
# The Slurm executor's decisions from tables, and the executor on a real store with a fake Slurm.
gs_add_gtest(NAME slurm_cycle_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/slurm_cycle_test.cpp
             LIBS gs_executor gs_service LABEL unit)
