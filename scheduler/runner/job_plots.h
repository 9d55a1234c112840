// What the status page draws of one finished shear job, read from its job.h5 (layout: README
// "Files"). Read-only; the caller checks the file against its recorded digest first.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "base/status.h"

namespace gs {

// The stress–strain loops of the averaged cycles and the per-cycle moduli:
//   {"gamma0_eff", "samples_per_cycle", "cycles_discard",
//    "cycles": [{"gamma": [...], "sigma_tilde": [...]}, ...],   one per averaged cycle
//    "mean_cycle": {"gamma", "sigma_tilde"},                      their sample-wise mean
//    "per_cycle": {"storage_modulus": [...], "loss_modulus": [...]},
//    "storage_modulus", "storage_modulus_err", "loss_modulus", "loss_modulus_err",
//    "snapshots": how many snapshots the file holds}
// σ̃ = σ_xy − its mean over the cycle, as the moduli are read off (engine/src/protocol.cpp).
// kCorruption when the file lacks a dataset or its series do not hold the cycles it says.
base::Result<nlohmann::json> ReadJobLoop(const std::string& job_h5);

// Snapshot `index` (0 .. count−1: Ωt = 0, π/2, π, 3π/2 of the last cycle) with its contacts as
// segments from grain i to grain j (the periodic image nearest to i) or, for a wall disk, to
// the disk's centre (along the contact normal at distance r_i + d₀/2):
//   {"index", "count", "phase", "N", "box_length",
//    "grains": {"x": [...], "y": [...], "diameter": [...]},
//    "contacts": {"x1", "y1", "x2", "y2", "fn": [...], "wall": [0|1, ...]}, "fn_max"}
// kNotFound when the file has no snapshot `index` ("count" says how many there are).
base::Result<nlohmann::json> ReadJobSnapshot(const std::string& job_h5, int index);

// How many snapshots job.h5 holds.
base::Result<int> CountJobSnapshots(const std::string& job_h5);

}  // namespace gs
