# gs_executor: the Slurm executor of `grainsweep serve`: decides when to submit, give back and
# cancel pilots (Slurm jobs running `grainsweep worker`), from the store and one squeue call.
add_library(gs_executor STATIC slurm_executor.cpp slurm_cycle.cpp)
target_include_directories(gs_executor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_executor PUBLIC gs_slurm gs_store gs_pool Threads::Threads PRIVATE gs_options)
