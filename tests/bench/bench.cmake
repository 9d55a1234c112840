# Benchmarks are not tests: built with the tests, never registered with CTest.
#   build/<preset>/tests/scheduler_bench [--seconds S] [--pollers P]
add_executable(scheduler_bench ${CMAKE_CURRENT_LIST_DIR}/scheduler_bench.cpp)
target_link_libraries(scheduler_bench PRIVATE gs_api gs_pool gs_fake_runner PkgConfig::HTTPLIB gs_options)
target_include_directories(scheduler_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
#   build/<preset>/tests/worker_load_bench [--workers W] [--seconds S] [--pollers P]
add_executable(worker_load_bench ${CMAKE_CURRENT_LIST_DIR}/worker_load_bench.cpp)
target_link_libraries(worker_load_bench PRIVATE gs_api gs_pool PkgConfig::HTTPLIB gs_options)
target_include_directories(worker_load_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
#   build/<preset>/tests/export_bench [--jobs J] [--exports E] [--bin GRAINSWEEP] [--dir DIR] [--keep]
add_executable(export_bench ${CMAKE_CURRENT_LIST_DIR}/export_bench.cpp)
target_link_libraries(export_bench PRIVATE gs_service gs_pool gs_store gs_spec PkgConfig::HTTPLIB gs_options)
target_include_directories(export_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(export_bench PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>")
add_dependencies(export_bench grainsweep)
#   build/<preset>/tests/hash_bench [--repeat R]
add_executable(hash_bench ${CMAKE_CURRENT_LIST_DIR}/hash_bench.cpp)
target_link_libraries(hash_bench PRIVATE gs_spec gs_base gs_options)
#   build/<preset>/tests/pilot_load_bench [--workers W] [--jobs J] [--seconds S] [--pilots P] ...
add_executable(pilot_load_bench ${CMAKE_CURRENT_LIST_DIR}/pilot_load_bench.cpp)
target_link_libraries(pilot_load_bench PRIVATE gs_api gs_pool gs_store gs_fake_runner PkgConfig::HTTPLIB gs_options)
target_include_directories(pilot_load_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(pilot_load_bench PRIVATE GRAINSWEEP_FAKE_BIN="$<TARGET_FILE:grainsweep-fake>")
add_dependencies(pilot_load_bench grainsweep-fake)
