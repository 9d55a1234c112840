# The scheduler: the job store, the worker pool with a fake runner, the HTTP API in-process.
gs_add_gtest(NAME store_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/store_test.cpp
             LIBS gs_graph gs_store SQLite::SQLite3 LABEL unit TIMEOUT 120)
gs_add_gtest(NAME pool_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/pool_test.cpp
             LIBS gs_service gs_pool gs_fake_runner LABEL unit TIMEOUT 120)
gs_add_gtest(NAME api_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/api_test.cpp
             LIBS gs_api gs_fake_runner PkgConfig::HTTPLIB LABEL unit TIMEOUT 120)
gs_add_gtest(NAME remote_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/remote_test.cpp
             LIBS gs_pool LABEL unit TIMEOUT 120)
gs_add_gtest(NAME executor_options_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/executor_options_test.cpp
             LIBS gs_cli LABEL unit TIMEOUT 60)
