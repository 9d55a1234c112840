# gs_base: what the engine and the scheduler both use: Status/Result, CRC-32, byte coding,
# durable files, portable random numbers. It depends on nothing but the standard library.
add_library(gs_base STATIC src/status.cpp src/crc32.cpp src/rng.cpp src/durable_file.cpp)
target_include_directories(gs_base PUBLIC include)
target_link_libraries(gs_base PRIVATE gs_options)
