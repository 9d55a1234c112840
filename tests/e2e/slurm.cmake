# The Slurm commands against a real cluster (scripts/test.sh starts one from ../shared/slurm).
gs_add_gtest(NAME slurm_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/slurm_e2e_test.cpp
             LIBS gs_slurm LABEL e2e TIMEOUT 300)
