# gs_api: the HTTP API over the service layer (and the pool's remote workers), and its client. The server side is GNU
# libmicrohttpd behind http_server.h (the only file that includes microhttpd.h); the client
# side is cpp-httplib, used only in client.cpp. web/* is embedded at build time.
pkg_check_modules(MHD REQUIRED IMPORTED_TARGET GLOBAL libmicrohttpd)
file(GLOB GS_WEB_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/web/*.html ${PROJECT_SOURCE_DIR}/web/*.js
     ${PROJECT_SOURCE_DIR}/web/*.css)
list(SORT GS_WEB_FILES)
# The page's charting library, from npm (web/package.json, web/package-lock.json; scripts/setup.sh
# runs `npm ci` in web/), embedded too so that the page works offline. Copied under the names
# the page loads them by (/web/NAME); a missing package stops the configuration.
set(GS_WEB_NPM_FILES
    "chart.umd.min.js=chart.js/dist/chart.umd.min.js"
    "chartjs-chart-error-bars.umd.js=chartjs-chart-error-bars/build/index.umd.js")
foreach(entry ${GS_WEB_NPM_FILES})
  string(REPLACE "=" ";" parts ${entry})
  list(GET parts 0 name)
  list(GET parts 1 source)
  set(source ${PROJECT_SOURCE_DIR}/web/node_modules/${source})
  if(NOT EXISTS ${source})
    message(FATAL_ERROR "The status page's charting library is missing: ${source} does not exist. "
                        "Install it with scripts/setup.sh (or: cd web && npm ci).")
  endif()
  configure_file(${source} ${CMAKE_CURRENT_BINARY_DIR}/web/${name} COPYONLY)
  list(APPEND GS_WEB_FILES ${CMAKE_CURRENT_BINARY_DIR}/web/${name})
endforeach()
set(GS_WEB_CPP ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp)
gs_embed_files(
  OUT ${GS_WEB_CPP}
  NAMESPACE gs::api
  SYMBOL kWebFiles
  HEADER api/web_assets.h
  COMMENT "Embedding the status page"
  FILES ${GS_WEB_FILES})

# The embedded charting library is one string literal of some 220 KB: longer than the 64 KiB
# that -Wpedantic (clang's -Woverlength-strings) expects every compiler to support. GCC and
# clang both take it.
set_source_files_properties(${GS_WEB_CPP} PROPERTIES COMPILE_OPTIONS -Wno-overlength-strings)
add_library(gs_api STATIC server.cpp http_server.cpp client.cpp worker_client.cpp ${GS_WEB_CPP})
target_include_directories(gs_api PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_api PUBLIC gs_service gs_pool gs_store gs_plan PRIVATE PkgConfig::HTTPLIB PkgConfig::MHD gs_options)
