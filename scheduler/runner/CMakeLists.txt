# gs_runner: one job on the engine (runner.h), what it leaves on disk (job_files.h, job_output.h)
# and what its result.json may hold (result_schema.h: schema/result.schema.json, embedded).
set(GS_RESULT_SCHEMA_CPP ${CMAKE_CURRENT_BINARY_DIR}/result_schema_json.cpp)
gs_embed_files(
  OUT ${GS_RESULT_SCHEMA_CPP}
  NAMESPACE gs
  SYMBOL kResultSchemaFiles
  HEADER runner/result_schema.h
  COMMENT "Embedding the result schema"
  FILES ${PROJECT_SOURCE_DIR}/schema/result.schema.json)
add_library(gs_runner STATIC runner.cpp job_output.cpp job_files.cpp job_plots.cpp
                             result_schema.cpp ${GS_RESULT_SCHEMA_CPP})
target_include_directories(gs_runner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_runner PUBLIC dem_core dem_io gs_spec nlohmann_json::nlohmann_json
                      PRIVATE gs_options)
