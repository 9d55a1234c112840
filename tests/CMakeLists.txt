include(GoogleTest)

# gs_add_gtest(NAME name SOURCES ... LIBS ... LABEL unit|physics|e2e|faults [TIMEOUT s])
# "unit" tests are fast and run in every preset (also under the sanitizers); "physics" and
# "e2e" tests are slow and run in the release build only; "faults" (kills, damaged files, a full
# disk) run on their own: ctest --test-dir build/release -L faults.
# Under ThreadSanitizer (GS_TSAN, scripts/test.sh --tsan) only the tests of GS_TSAN_TESTS, those
# that exercise threads, are built and registered: the others run single-threaded code that the
# ASan build checks, and building and running the whole suite under TSan costs CI too much.
set(GS_TSAN_TESTS http_server_test store_test pool_test api_test remote_test
    CACHE STRING "The tests built and run under GS_TSAN")
function(gs_add_gtest)
  cmake_parse_arguments(T "" "NAME;LABEL;TIMEOUT;RESOURCE_LOCK" "SOURCES;LIBS" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  # Tests that share one resource (the Slurm cluster's two CPUs) run one at a time.
  set(lock "")
  if(T_RESOURCE_LOCK)
    set(lock RESOURCE_LOCK ${T_RESOURCE_LOCK})
  endif()
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main gs_options)
  target_include_directories(${T_NAME} PRIVATE ${PROJECT_SOURCE_DIR}/engine/src ${PROJECT_SOURCE_DIR}/tests)
  if(GS_TSAN AND NOT T_NAME IN_LIST GS_TSAN_TESTS)
    set_target_properties(${T_NAME} PROPERTIES EXCLUDE_FROM_ALL ON)
    return()
  endif()
  gtest_discover_tests(${T_NAME} PROPERTIES LABELS ${T_LABEL} TIMEOUT ${T_TIMEOUT} ${lock}
                       DISCOVERY_TIMEOUT 60)
endfunction()

# The fake job runner, for tests only, and grainsweep-fake: the grainsweep command line with the
# fake runner in place of the engine (its job keys in a namespace of their own), for end-to-end
# tests that need many quick jobs. Neither is part of the shipped grainsweep binary.
add_library(gs_fake_runner STATIC common/fake_runner.cpp)
target_include_directories(gs_fake_runner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gs_fake_runner PUBLIC gs_pool PRIVATE gs_options)
add_executable(grainsweep-fake common/fake_main.cpp)
target_link_libraries(grainsweep-fake PRIVATE gs_cli gs_fake_runner gs_options)

file(GLOB GS_TEST_FRAGMENTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/*.cmake)
list(SORT GS_TEST_FRAGMENTS)
foreach(fragment ${GS_TEST_FRAGMENTS})
  include(${fragment})
endforeach()
