// What a finished job leaves behind: result.json (the summary, with units) and job.h5 (every
// parameter as attributes; time series, moduli, angular distributions and snapshots as
// datasets). The layout is documented in README.md ("Files").
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "base/status.h"
#include "dem/protocol.h"

namespace gs {

struct PreparationInfo {
  std::string prep_key;
  std::int64_t growth_steps = 0, compression_steps = 0;
};

nlohmann::json ResultJson(const dem::JobParams& job, const std::string& job_key,
                          const PreparationInfo& prep, const dem::ShearResult& r);

// Writes path via a temporary file unique to this writer, fsync and a rename.
base::Status WriteJobH5(const std::string& path, const dem::JobParams& job,
                        const std::string& job_key, const PreparationInfo& prep,
                        const dem::ShearResult& r, const nlohmann::json& result);

// The prepared packing as a readable HDF5 file (positions, diameters, walls).
base::Status WritePreparedH5(const std::string& path, const dem::JobParams& job,
                             const std::string& prep_key, const dem::World& world,
                             double box_length, const PreparationInfo& prep);

}  // namespace gs
