#include "plan/speed.h"

#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "base/durable_file.h"
#include "base/text.h"
#include "dem/scenes.h"
#include "dem/version.h"

namespace gs::plan {
namespace {

constexpr const char* kFile = "engine-speed.json";

}  // namespace

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      if (colon != std::string::npos && colon + 2 <= line.size()) return line.substr(colon + 2);
    }
  }
  return "unknown CPU";
}

Speed Calibrate() {
  dem::ContactParams contact;
  auto world = dem::MakePeriodicPacking(kCalibrationN, 0.84, 1, contact);
  if (!world.ok()) return {0, "calibration failed: " + world.status().message()};
  world->SetFriction(1.0);
  world->Step(200);  // warm the caches and the neighbour list
  constexpr std::int64_t kChunk = 200;
  std::int64_t steps = 0;
  const auto t0 = std::chrono::steady_clock::now();
  double seconds = 0;
  while (seconds < kCalibrationSeconds) {
    world->Step(kChunk);
    steps += kChunk;
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  const double speed = static_cast<double>(kCalibrationN) * static_cast<double>(steps) / seconds;
  char buf[256];
  std::snprintf(buf, sizeof buf, "calibrated %s: N=%d periodic packing, %lld steps in %.2f s",
                base::UtcNow("%Y-%m-%d %H:%M UTC").c_str(), kCalibrationN,
                static_cast<long long>(steps), seconds);
  return {speed, buf};
}

Speed MeasuredSpeed(const std::string& data_dir) {
  const std::string engine = dem::kEngineVersion, cpu = CpuModel();
  const std::string path = data_dir.empty() ? "" : data_dir + "/" + kFile;
  if (!path.empty()) {
    if (auto text = base::ReadWholeFile(path); text.ok()) {
      const auto doc = nlohmann::json::parse(*text, nullptr, false);
      if (doc.is_object() && doc.value("engine", "") == engine && doc.value("cpu", "") == cpu &&
          doc.value("particle_steps_per_s", 0.0) > 0) {
        return {doc["particle_steps_per_s"].get<double>(),
                doc.value("source", std::string()) + " (" + path + ")"};
      }
    }
  }
  Speed s = Calibrate();
  s.source += ", " + cpu + ", engine " + engine;
  std::error_code ec;
  if (!path.empty() && s.particle_steps_per_s > 0 && std::filesystem::is_directory(data_dir, ec)) {
    const nlohmann::json doc = {{"engine", engine},
                                {"cpu", cpu},
                                {"particle_steps_per_s", s.particle_steps_per_s},
                                {"source", s.source}};
    (void)base::WriteFileAtomically(path, doc.dump(2) + "\n");
  }
  return s;
}

}  // namespace gs::plan
