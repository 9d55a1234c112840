cmake_minimum_required(VERSION 3.25)
project(grainsweep VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(GS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GS_BUILD_TESTS "Build the test suite" ON)

find_package(PkgConfig REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(ZLIB REQUIRED)
pkg_check_modules(HDF5 REQUIRED IMPORTED_TARGET hdf5)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

# Identical bits across builds: no contraction of a*b+c into FMA, no fast-math.
set(GS_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion -Werror)
# clang checks the lock annotations of base/thread_annotations.h (GS_GUARDED_BY, ...); GCC has
# no such analysis and ignores them.
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  list(APPEND GS_WARNINGS -Wthread-safety)
endif()
add_library(gs_options INTERFACE)
target_compile_options(gs_options INTERFACE ${GS_WARNINGS} -ffp-contract=off)
option(GS_TSAN "Build with ThreadSanitizer (not together with GS_SANITIZE)" OFF)
if(GS_TSAN)
  target_compile_options(gs_options INTERFACE -fsanitize=thread -fno-omit-frame-pointer)
  target_link_options(gs_options INTERFACE -fsanitize=thread)
endif()
if(GS_SANITIZE)
  target_compile_options(gs_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                              -fno-sanitize-recover=undefined)
  target_link_options(gs_options INTERFACE -fsanitize=address,undefined)
endif()
# base/assert.h: GS_ASSERT is on in debug builds and wherever a sanitizer or the fuzzer looks;
# the engine's expensive GS_VALIDATE scans only where ASan looks too. For every translation unit,
# tests included, so that an inline function is the same everywhere.
if(GS_SANITIZE OR GS_TSAN OR GS_FUZZ)
  add_compile_definitions(GS_ENABLE_ASSERTS)
endif()
if(GS_SANITIZE OR GS_FUZZ)
  add_compile_definitions(GS_ENABLE_VALIDATE)
endif()
# libFuzzer targets (tests/fuzz), in a build of their own: `cmake --preset fuzz` (clang-14).
# Every library is instrumented for coverage and ASan+UBSan; only the targets link libFuzzer.
option(GS_FUZZ "Build the libFuzzer targets in tests/fuzz (clang only)" OFF)
if(GS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "GS_FUZZ needs clang (CC=clang-14 CXX=clang++-14, or --preset fuzz)")
  endif()
  target_compile_options(gs_options INTERFACE -fsanitize=fuzzer-no-link,address,undefined
                                              -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(gs_options INTERFACE -fsanitize=address,undefined)
endif()

execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE GS_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT GS_GIT_COMMIT)
  set(GS_GIT_COMMIT "unknown")
endif()

add_subdirectory(base)
add_subdirectory(engine)
add_subdirectory(scheduler)

if(GS_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

if(GS_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
