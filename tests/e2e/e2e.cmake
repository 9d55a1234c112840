# End-to-end tests against a real grainsweep process (label e2e: release test preset only).
gs_add_gtest(NAME e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/e2e_test.cpp
             LIBS gs_api PkgConfig::HTTPLIB SQLite::SQLite3 LABEL e2e TIMEOUT 1200)
target_compile_definitions(e2e_test PRIVATE GRAINSWEEP_BIN="$<TARGET_FILE:grainsweep>")
add_dependencies(e2e_test grainsweep)
if(TARGET gs_runner)
  target_compile_definitions(e2e_test PRIVATE GS_E2E_HAVE_RUNNER=1)
endif()
