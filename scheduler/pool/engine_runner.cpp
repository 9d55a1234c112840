#include "pool/job_runner.h"

namespace gs::pool {

JobRunner EngineRunner() {
  return {RunPreparation, RunJob};
}

}  // namespace gs::pool
