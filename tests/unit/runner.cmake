gs_add_gtest(NAME runner_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/runner_test.cpp
             LIBS gs_runner LABEL unit TIMEOUT 900)
gs_add_gtest(NAME job_physics_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/job_physics_test.cpp
             LIBS gs_runner LABEL physics TIMEOUT 2400)
# The result schema and its reader; the same file read by Python's jsonschema.
gs_add_gtest(NAME result_schema_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/result_schema_test.cpp
             LIBS gs_runner LABEL unit)
target_compile_definitions(result_schema_test PRIVATE GS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_test(NAME ResultSchemaPython.TheSchemaIsValidAndReadAlike
         COMMAND python3 ${CMAKE_CURRENT_LIST_DIR}/result_schema_check.py ${PROJECT_SOURCE_DIR})
set_tests_properties(ResultSchemaPython.TheSchemaIsValidAndReadAlike PROPERTIES LABELS unit)
