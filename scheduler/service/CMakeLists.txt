# gs_service: the campaign and job operations (submit, extend, cancel, resume, the status views,
# results, fits, export) that the HTTP API and the CLI share. It uses the store and the pool and
# knows nothing of HTTP: api/ maps routes to it, cli/ calls it with --db.
add_library(gs_service STATIC service.cpp views.cpp fits.cpp export.cpp discard.cpp)
target_include_directories(gs_service PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_service PUBLIC gs_pool gs_store gs_spec gs_runner gs_base
                                 nlohmann_json::nlohmann_json PRIVATE gs_options)
