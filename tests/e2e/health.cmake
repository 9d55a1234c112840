# GET /api/health, /metrics and `status --server` of a real `grainsweep serve` whose data
# directory or database is on a tiny tmpfs (a private mount namespace: skipped where mounting is
# not allowed). Label e2e: release test preset only.
gs_add_gtest(NAME health_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/health_e2e_test.cpp
             LIBS gs_api LABEL e2e TIMEOUT 300)
target_compile_definitions(health_e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>")
add_dependencies(health_e2e_test grainsweep)
