# The HTTP layer alone (api/http_server.h), with short limits.
gs_add_gtest(NAME http_server_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/http_server_test.cpp
             LIBS gs_api LABEL unit TIMEOUT 120)
