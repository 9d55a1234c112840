include(GoogleTest)

# gs_add_gtest(NAME name SOURCES ... LIBS ... LABEL unit|physics|e2e [TIMEOUT s])
# "unit" tests are fast and run in every preset (also under the sanitizers); "physics" and
# "e2e" tests are slow and run in the release build only.
function(gs_add_gtest)
  cmake_parse_arguments(T "" "NAME;LABEL;TIMEOUT" "SOURCES;LIBS" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main gs_options)
  target_include_directories(${T_NAME} PRIVATE ${PROJECT_SOURCE_DIR}/engine/src ${PROJECT_SOURCE_DIR}/tests)
  gtest_discover_tests(${T_NAME} PROPERTIES LABELS ${T_LABEL} TIMEOUT ${T_TIMEOUT}
                       DISCOVERY_TIMEOUT 60)
endfunction()

file(GLOB GS_TEST_FRAGMENTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/*.cmake)
list(SORT GS_TEST_FRAGMENTS)
foreach(fragment ${GS_TEST_FRAGMENTS})
  include(${fragment})
endforeach()
