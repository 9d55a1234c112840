# gs_pool: running work: worker threads that run the store's jobs through a JobRunner, the
# record of each outcome (with the fit of a group its last job completes, and the refine round
# that follows it), remote workers.
add_library(gs_pool STATIC pool.cpp outcome.cpp remote.cpp fits.cpp refine.cpp engine_runner.cpp
                           disk_check.cpp)
target_include_directories(gs_pool PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_pool PUBLIC gs_store gs_graph gs_spec gs_runner Threads::Threads PRIVATE gs_options)
