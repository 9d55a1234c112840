gs_add_gtest(NAME spec_test
             SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/unit/spec_test.cpp
             LIBS gs_spec LABEL unit)
# The schema files are read from the source tree, where the test checks them against the parser.
target_compile_definitions(spec_test PRIVATE GS_SCHEMA_DIR="${PROJECT_SOURCE_DIR}/schema")
gs_add_gtest(NAME lever_arm_spec_test SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/unit/lever_arm_spec_test.cpp
             LIBS gs_spec LABEL unit)
