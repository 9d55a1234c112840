# gs_pool: worker threads that run the store's jobs through a JobRunner, plus the campaign
# views (JSON) and fit bookkeeping shared by the CLI and the HTTP API.
add_library(gs_pool STATIC pool.cpp fits.cpp views.cpp fake_runner.cpp engine_runner.cpp)
target_include_directories(gs_pool PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_pool PUBLIC gs_store gs_spec Threads::Threads PRIVATE gs_options)
if(TARGET gs_runner)
  target_link_libraries(gs_pool PUBLIC gs_runner)
  target_compile_definitions(gs_pool PRIVATE GS_HAVE_RUNNER=1)
endif()
