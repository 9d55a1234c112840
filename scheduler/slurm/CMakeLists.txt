# gs_slurm: the Slurm commands of the Slurm executor (sbatch, squeue, scancel, sacct) and what
# their answers mean. It runs programs; it knows nothing of the store, the pool or HTTP.
add_library(gs_slurm STATIC slurm.cpp command.cpp)
target_include_directories(gs_slurm PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_slurm PUBLIC gs_base PRIVATE gs_options)
