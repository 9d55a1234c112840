#include "dem/version.h"

namespace dem {

const char* EngineVersion() {
  return kEngineVersion;
}
const char* EngineCommit() {
  return GS_GIT_COMMIT;
}

}  // namespace dem
