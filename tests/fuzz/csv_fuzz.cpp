// ReadModuliCsvText (the table of `grainsweep fit`) on any bytes: no crash, sanitizer report or
// exception; an error is InvalidArgument with a short, valid UTF-8 message; accepted points
// have finite coordinates and job ids that dump as JSON (as `fit --json` writes them). mu and
// Omega are finite where the table gives them and NaN (unknown) in every row where it does not.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fit/fit.h"
#include "fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const auto points = gs::fit::ReadModuliCsvText(text, "fuzz.csv");
  if (!points.ok()) {
    GS_FUZZ_CHECK(points.status().code() == base::StatusCode::kInvalidArgument);
    gs::fuzz::CheckMessage(points.status().message(), 400);
    return 0;
  }
  GS_FUZZ_CHECK(!points->empty());
  const bool mu_known = !std::isnan(points->front().mu);
  const bool omega_known = !std::isnan(points->front().omega_hat_over_2pi);
  for (const gs::fit::ModulusPoint& p : *points) {
    GS_FUZZ_CHECK(std::isfinite(p.pressure_hat) && std::isfinite(p.gamma0_eff));
    GS_FUZZ_CHECK(mu_known ? std::isfinite(p.mu) : std::isnan(p.mu));
    GS_FUZZ_CHECK(omega_known ? std::isfinite(p.omega_hat_over_2pi)
                              : std::isnan(p.omega_hat_over_2pi));
    (void)nlohmann::json(p.job_id).dump();
  }
  return 0;
}
