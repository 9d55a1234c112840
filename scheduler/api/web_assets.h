// The status page (web/*), embedded at build time.
#pragma once

#include "base/embedded_file.h"

namespace gs::api {

extern const base::EmbeddedFiles kWebFiles;

}  // namespace gs::api
