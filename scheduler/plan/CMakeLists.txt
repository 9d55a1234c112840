# gs_plan: what a sweep spec will cost before it runs (jobs, particle-steps, CPU-hours, wall
# time) at this machine's measured engine speed.
add_library(gs_plan STATIC cost.cpp speed.cpp estimates.cpp)
target_include_directories(gs_plan PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_plan PUBLIC gs_spec dem_core gs_base PRIVATE gs_options)
