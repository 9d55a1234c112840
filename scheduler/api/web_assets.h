// The status page (web/*), embedded at build time.
#pragma once

namespace gs::api {

struct EmbeddedFile {
  const char* name;
  const char* text;
};
extern const EmbeddedFile kWebFiles[];
extern const int kWebFiles_count;

}  // namespace gs::api
