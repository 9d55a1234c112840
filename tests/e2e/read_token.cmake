# `grainsweep serve` beyond loopback (--bind 0.0.0.0, reached on 127.0.0.1): the read routes
# need the token unless --public-read; the health check and the status page never do.
gs_add_gtest(NAME read_token_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/read_token_e2e_test.cpp
             LIBS gs_api SQLite::SQLite3 LABEL e2e TIMEOUT 300)
target_compile_definitions(read_token_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>"
                           GRAINSWEEP_FAKE_BIN="$<TARGET_FILE:grainsweep-fake>")
add_dependencies(read_token_e2e_test grainsweep grainsweep-fake)
