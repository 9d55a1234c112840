# The grainsweep binary: build/<preset>/grainsweep.
add_executable(grainsweep main.cpp cmd_simulate.cpp cmd_bench.cpp cmd_fit.cpp cmd_campaign.cpp)
target_include_directories(grainsweep PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(grainsweep PRIVATE gs_api gs_pool gs_store gs_spec gs_fit CLI11::CLI11
                                         Threads::Threads gs_options)
if(TARGET gs_runner)
  target_link_libraries(grainsweep PRIVATE gs_runner)
endif()
set_target_properties(grainsweep PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
