// This machine's engine speed, in particle-steps per second on one core, for plan/cost.h.
//
// Measured by a short calibration: a periodic packing of kCalibrationN grains at phi = 0.84
// with mu = 1, stepped for about kCalibrationSeconds of one thread. The figure is kept in
// DATA/engine-speed.json with the engine version and the CPU model, and measured again when
// either differs (or the file is missing or unreadable). It says where it came from.
#pragma once

#include <string>

#include "base/status.h"

namespace gs::plan {

inline constexpr int kCalibrationN = 512;
inline constexpr double kCalibrationSeconds = 0.3;

struct Speed {
  double particle_steps_per_s = 0;
  std::string source;  // e.g. "calibrated 2026-12-16 21:50 UTC, N=512, 0.31 s, <cpu>"
};

// "model name" of /proc/cpuinfo, or "unknown CPU".
std::string CpuModel();

// Runs the calibration (no file).
Speed Calibrate();

// The cached figure of data_dir when it matches this engine and CPU; otherwise calibrates and
// writes it there when data_dir is an existing directory (never creates one). "" data_dir:
// calibrate, write nothing.
Speed MeasuredSpeed(const std::string& data_dir);

}  // namespace gs::plan
