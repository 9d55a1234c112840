# gs_spec: sweep and job specs (parse, validate, expand, content keys). No I/O.
add_library(gs_spec STATIC
  spec.cpp
  keys.cpp
  fields.cpp
  checks.cpp
  json_text.cpp
)
target_include_directories(gs_spec PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_spec PUBLIC dem_core nlohmann_json::nlohmann_json
                      PRIVATE gs_options)
