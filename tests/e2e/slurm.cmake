# Against a real Slurm cluster (scripts/test.sh starts one from ../shared/slurm): the Slurm
# commands, and the Slurm executor of `grainsweep serve` with the shipped binary and the engine.
# They share the cluster's CPUs, so they run one at a time.
gs_add_gtest(NAME slurm_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/slurm_e2e_test.cpp
             LIBS gs_slurm LABEL e2e TIMEOUT 300 RESOURCE_LOCK slurm_cluster)
gs_add_gtest(NAME slurm_executor_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/slurm_executor_e2e_test.cpp
             LIBS gs_executor gs_api PkgConfig::HTTPLIB SQLite::SQLite3 LABEL e2e TIMEOUT 900
             RESOURCE_LOCK slurm_cluster)
target_compile_definitions(slurm_executor_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>"
                           GRAINSWEEP_FAKE_BIN="$<TARGET_FILE:grainsweep-fake>")
add_dependencies(slurm_executor_e2e_test grainsweep grainsweep-fake)
