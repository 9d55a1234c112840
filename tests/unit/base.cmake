# The base library: CRC, random numbers, durable files.
gs_add_gtest(NAME base_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/base_test.cpp
             LIBS gs_base Threads::Threads LABEL unit)
# Files opened inside a directory by an untrusted relative path.
gs_add_gtest(NAME contained_file_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/contained_file_test.cpp
             LIBS gs_base LABEL unit)
# GS_ASSERT / GS_VALIDATE: the failure path and when a check is evaluated.
gs_add_gtest(NAME assert_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/assert_test.cpp
             LIBS gs_base LABEL unit)
# SHA-256 (libcrypto) against FIPS 180-4's examples.
gs_add_gtest(NAME sha256_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/sha256_test.cpp
             LIBS gs_base LABEL unit)
# The rooms' arrows (scheduler/arrows.txt): no #include crosses one, and the list of crossings
# still to remove only shrinks.
add_test(NAME Arrows.NoIncludeCrossesAForbiddenArrow
         COMMAND python3 ${CMAKE_CURRENT_LIST_DIR}/arrows_check.py ${PROJECT_SOURCE_DIR})
set_tests_properties(Arrows.NoIncludeCrossesAForbiddenArrow PROPERTIES LABELS unit)
