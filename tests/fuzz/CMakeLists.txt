# libFuzzer targets, built only with GS_FUZZ (the fuzz preset); scripts/fuzz.sh runs them all.
# A target is tests/fuzz/<name>_fuzz.cpp defining LLVMFuzzerTestOneInput, its seed inputs in
# tests/fuzz/corpus/<name>/ and optionally a dictionary tests/fuzz/<name>.dict. Adding one:
#   gs_add_fuzzer(<name> <libraries it needs>)
add_custom_target(fuzz_targets)

function(gs_add_fuzzer name)
  add_executable(${name}_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/${name}_fuzz.cpp)
  target_link_libraries(${name}_fuzz PRIVATE ${ARGN} gs_options)
  target_include_directories(${name}_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzz_targets ${name}_fuzz)
endfunction()

gs_add_fuzzer(sweep_spec gs_spec)
gs_add_fuzzer(job_spec gs_spec)
gs_add_fuzzer(csv gs_fit)
gs_add_fuzzer(state dem_core)
# The state fuzzer reads the engine's private image envelope (engine/src/state_image.h).
target_include_directories(state_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/engine/src)
# The API's request handling in-process (api/server.h ServeInProcess) on a real store.
gs_add_fuzzer(http_request gs_api gs_pool gs_store)
