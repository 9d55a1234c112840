# The base library: CRC, random numbers, durable files.
gs_add_gtest(NAME base_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/base_test.cpp
             LIBS gs_base Threads::Threads LABEL unit)
# Files opened inside a directory by an untrusted relative path.
gs_add_gtest(NAME contained_file_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/contained_file_test.cpp
             LIBS gs_base LABEL unit)
