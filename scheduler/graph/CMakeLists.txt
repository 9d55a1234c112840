# gs_graph: a campaign's job graph, from a validated sweep spec to the store's rows (expansion,
# content keys, preparations shared by key) and the submit and extend built on it.
add_library(gs_graph STATIC graph.cpp)
target_include_directories(gs_graph PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_graph PUBLIC gs_store gs_spec Threads::Threads PRIVATE gs_options)
