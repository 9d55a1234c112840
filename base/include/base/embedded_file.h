// Text files embedded into the binary at build time (the status page, the schema migrations).
//
// A module embeds files with gs_embed_files (base/CMakeLists.txt), which generates the table's
// definition; the module's header declares it:
//   extern const base::EmbeddedFiles kWebFiles;
// Each entry is the file's name without its folder and its whole text.
#pragma once

#include <span>

namespace base {

struct EmbeddedFile {
  const char* name;
  const char* text;
};
using EmbeddedFiles = std::span<const EmbeddedFile>;

}  // namespace base
