# gs_api: the HTTP API over the store and the pool, and its client. The server side is GNU
# libmicrohttpd behind http_server.h (the only file that includes microhttpd.h); the client
# side is cpp-httplib, used only in client.cpp. web/* is embedded at build time.
pkg_check_modules(MHD REQUIRED IMPORTED_TARGET GLOBAL libmicrohttpd)
file(GLOB GS_WEB_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/web/*.html ${PROJECT_SOURCE_DIR}/web/*.js
     ${PROJECT_SOURCE_DIR}/web/*.css)
list(SORT GS_WEB_FILES)
set(GS_WEB_CPP ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp)
add_custom_command(
  OUTPUT ${GS_WEB_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${GS_WEB_CPP} -DNAMESPACE=gs::api -DSYMBOL=kWebFiles
          -DHEADER=api/web_assets.h "-DFILES=${GS_WEB_FILES}"
          -P ${PROJECT_SOURCE_DIR}/scheduler/store/embed_files.cmake
  DEPENDS ${GS_WEB_FILES} ${PROJECT_SOURCE_DIR}/scheduler/store/embed_files.cmake
  COMMENT "Embedding the status page"
  VERBATIM)

add_library(gs_api STATIC server.cpp http_server.cpp client.cpp worker_client.cpp ${GS_WEB_CPP})
target_include_directories(gs_api PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gs_api PUBLIC gs_pool gs_store PRIVATE PkgConfig::HTTPLIB PkgConfig::MHD gs_options)
