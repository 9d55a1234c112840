# The base library: CRC, random numbers, durable files.
gs_add_gtest(NAME base_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/base_test.cpp
             LIBS gs_base Threads::Threads LABEL unit)
