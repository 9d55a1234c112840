# gs_pool: worker threads that run the store's jobs through a JobRunner, plus the campaign
# views (JSON) and fit bookkeeping shared by the CLI and the HTTP API.
add_library(gs_pool STATIC pool.cpp outcome.cpp remote.cpp fits.cpp views.cpp engine_runner.cpp
                           export.cpp discard.cpp)
target_include_directories(gs_pool PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_pool PUBLIC gs_store gs_spec gs_runner Threads::Threads PRIVATE gs_options)
