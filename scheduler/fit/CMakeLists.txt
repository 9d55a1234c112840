# gs_fit: collapse fits of the storage and loss moduli (beta', beta'', G'_res) per fit group.
add_library(gs_fit STATIC fit.cpp analysis.cpp collapse.cpp exponent.cpp csv.cpp format.cpp least_squares.cpp
                   refine.cpp)
target_include_directories(gs_fit PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_fit PUBLIC gs_base Eigen3::Eigen nlohmann_json::nlohmann_json
                             PRIVATE gs_options)
