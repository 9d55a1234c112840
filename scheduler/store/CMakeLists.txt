# gs_store: the SQLite job store (campaigns, jobs, results, fits, events) and its migrations,
# one file per room (see store.h).
# The migrations in schema/*.sql are embedded into the library at build time, so the binary
# carries exactly the migration set it was built and tested with.
file(GLOB GS_SCHEMA_SQL CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/schema/[0-9][0-9][0-9][0-9]_*.sql)
list(SORT GS_SCHEMA_SQL)
set(GS_SCHEMA_CPP ${CMAKE_CURRENT_BINARY_DIR}/schema_sql.cpp)
gs_embed_files(
  OUT ${GS_SCHEMA_CPP}
  NAMESPACE gs::store
  SYMBOL kMigrationFiles
  HEADER store/migrations.h
  COMMENT "Embedding schema migrations"
  FILES ${GS_SCHEMA_SQL})

add_library(
  gs_store STATIC
  connection.cpp rows.cpp campaigns.cpp campaign_jobs.cpp jobs.cpp results.cpp fits.cpp events.cpp
  migrations.cpp writable.cpp export_rows.cpp ${GS_SCHEMA_CPP})
target_include_directories(gs_store PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_store PUBLIC SQLite::SQLite3 gs_base nlohmann_json::nlohmann_json
                               PRIVATE gs_options)
