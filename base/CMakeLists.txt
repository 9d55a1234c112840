# gs_base: what the engine and the scheduler both use: Status/Result, CRC-32, SHA-256, byte
# coding, durable files, portable random numbers, small text helpers, embedded files, assertions.
# It depends on the standard library, zlib (CRC-32) and OpenSSL's libcrypto (SHA-256).
add_library(gs_base STATIC src/status.cpp src/crc32.cpp src/rng.cpp src/durable_file.cpp
                            src/text.cpp src/contained_file.cpp src/assert.cpp src/sha256.cpp)
target_include_directories(gs_base PUBLIC include)
target_link_libraries(gs_base PRIVATE ZLIB::ZLIB OpenSSL::Crypto gs_options)

# gs_embed_files(OUT file.cpp NAMESPACE ns SYMBOL kFiles HEADER dir/header.h COMMENT "..."
#                FILES a b ...): a build step that writes OUT, the definition of the table
# `const base::EmbeddedFiles ns::kFiles` (base/embedded_file.h) that HEADER declares, holding
# FILES; OUT is written again when one of them changes.
function(gs_embed_files)
  cmake_parse_arguments(EMBED "" "OUT;NAMESPACE;SYMBOL;HEADER;COMMENT" "FILES" ${ARGN})
  set(script ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/embed_files.cmake)
  add_custom_command(
    OUTPUT ${EMBED_OUT}
    COMMAND ${CMAKE_COMMAND} -DOUT=${EMBED_OUT} -DNAMESPACE=${EMBED_NAMESPACE}
            -DSYMBOL=${EMBED_SYMBOL} -DHEADER=${EMBED_HEADER} "-DFILES=${EMBED_FILES}" -P ${script}
    DEPENDS ${EMBED_FILES} ${script}
    COMMENT "${EMBED_COMMENT}"
    VERBATIM)
endfunction()
