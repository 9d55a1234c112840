add_library(gs_runner STATIC runner.cpp job_output.cpp job_files.cpp job_plots.cpp)
target_include_directories(gs_runner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_runner PUBLIC dem_core dem_io gs_spec nlohmann_json::nlohmann_json
                      PRIVATE gs_options)
