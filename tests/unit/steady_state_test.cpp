// The steady-state test of cycles_discard "auto": its false-alarm rate under white noise, its
// power against a decaying transient, and the shear stage's decision across a restore.
#include "dem/steady_state.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "base/rng.h"
#include "common/tiny_stages.h"
#include "dem/moduli.h"
#include "dem/protocol.h"

namespace dem {
namespace {

TEST(SteadyState, CriticalValueIsTheTwoDegreeStudentQuantile) {
  // P(|T| > t) = 1 - t / sqrt(2 + t^2) for 2 degrees of freedom.
  const double t = kSteadyTCritical;
  EXPECT_NEAR(1 - t / std::sqrt(2 + t * t), kSteadyAlpha, 1e-12);
}

TEST(SteadyState, TrendOfALineAndOfAConstant) {
  const std::vector<double> flat = {2.0, 2.0, 2.0, 2.0};
  EXPECT_EQ(TrendOf(flat).t, 0.0);
  const std::vector<double> line = {1.0, 1.1, 1.2, 1.3};
  const Trend tr = TrendOf(line);
  EXPECT_NEAR(tr.slope, 0.1, 1e-12);
  EXPECT_LT(tr.standard_error, 1e-12);
  // Noiseless: the 0.1% floor alone, 0.1 / (1e-3 * 1.15).
  EXPECT_NEAR(tr.t, 0.1 / (1e-3 * 1.15), 1e-6);
}

// White noise around 0 (no floor): each modulus alarms at the nominal 10%, both pass 81%.
TEST(SteadyState, WhiteNoiseFalseAlarmRateIsTenPercentPerModulusSeeded) {
  base::Normal noise(20261216);
  constexpr int kTrials = 40000;
  int alarms_storage = 0, steady = 0;
  std::vector<double> g1(kSteadyWindow), g2(kSteadyWindow);
  for (int k = 0; k < kTrials; ++k) {
    for (int c = 0; c < kSteadyWindow; ++c) {
      g1[c] = noise();
      g2[c] = noise();
    }
    const SteadyVerdict v = TestSteady(g1, g2);
    alarms_storage += std::abs(v.t_storage) >= kSteadyTCritical;
    steady += v.steady;
  }
  const double rate = static_cast<double>(alarms_storage) / kTrials;
  const double pass = static_cast<double>(steady) / kTrials;
  // 4 standard deviations of a binomial proportion over 40 000 trials: 0.006.
  EXPECT_NEAR(rate, kSteadyAlpha, 0.006) << rate;
  EXPECT_NEAR(pass, (1 - kSteadyAlpha) * (1 - kSteadyAlpha), 0.008) << pass;
  // Around a mean of 1 with 0.1% noise the floor halves |t|: far fewer alarms.
  int alarms_floored = 0;
  for (int k = 0; k < 10000; ++k) {
    for (int c = 0; c < kSteadyWindow; ++c) g1[c] = 1 + 1e-3 * noise();
    alarms_floored += std::abs(TrendOf(g1).t) >= kSteadyTCritical;
  }
  EXPECT_LT(alarms_floored, 10000 * kSteadyAlpha / 2);
}

// The decision as the shear stage makes it: after each cycle n >= min, test the last window.
int CyclesDiscarded(const std::vector<double>& storage, const std::vector<double>& loss, int min,
                    int max) {
  for (int n = min; n <= max; ++n) {
    const std::span<const double> s(storage.data(), static_cast<std::size_t>(n));
    const std::span<const double> l(loss.data(), static_cast<std::size_t>(n));
    if (TestSteady(s, l).steady) return n;
  }
  return max;
}

// G' relaxes from +40% as exp(-c / 2) with 1% noise, G'' from -30% as exp(-c / 1.5): the test
// keeps discarding until the transient left in the first averaged cycle is about the noise
// (n = 7..10 mostly), and stops while it is still 1.5 noise widths (n <= 6) in about 1%.
TEST(SteadyState, DetectsADecayingTransientSeeded) {
  base::Normal noise(7);
  constexpr int kSeries = 2000, kMax = 30;
  int early = 0;
  double mean_discarded = 0;
  for (int k = 0; k < kSeries; ++k) {
    std::vector<double> g1(kMax), g2(kMax);
    for (int c = 0; c < kMax; ++c) {
      g1[c] = 1.0 + 0.4 * std::exp(-c / 2.0) + 0.01 * noise();
      g2[c] = 0.5 * (1.0 - 0.3 * std::exp(-c / 1.5)) + 0.005 * noise();
    }
    const int n = CyclesDiscarded(g1, g2, kSteadyMinCycles, kMax);
    mean_discarded += n;
    // Stopping while the first averaged cycle's G' is still 1.5 noise widths off (n <= 6).
    early += 0.4 * std::exp(-n / 2.0) > 0.015;
  }
  mean_discarded /= kSeries;
  EXPECT_EQ(
      CyclesDiscarded(std::vector<double>(kMax, 1.0), std::vector<double>(kMax, 0.5), 4, kMax), 4);
  EXPECT_GT(mean_discarded, 7.5);
  EXPECT_LT(mean_discarded, 10.5);
  EXPECT_LT(early, kSeries * 3 / 100) << "stopped early in " << early << " of " << kSeries;
}

TEST(SteadyState, WaveformModuliAreAnalyzeCyclesBitForBit) {
  base::Normal noise(3);
  std::vector<double> sigma(40);
  for (std::size_t k = 0; k < sigma.size(); ++k) {
    sigma[k] = 1e-3 * std::sin(2 * 3.14159 * static_cast<double>(k) / 40) + 1e-5 * noise();
  }
  const WaveformModuli w = WaveformModuliOf(sigma, 0.01);
  const CycleModuli m = AnalyzeCycle(sigma, 0.01, 0.1);
  EXPECT_EQ(w.storage, m.storage_modulus);
  EXPECT_EQ(w.loss, m.loss_modulus);
}

// --- the shear stage ------------------------------------------------------------------------

JobParams AutoJob() {
  JobParams j = testing::TinyJob();
  j.gamma0_eff = 0.05;
  j.shear.cycles_average = 2;
  j.shear.snapshots = 2;
  j.shear.steady = {true, 4, 8};
  return j;
}

struct ShearRun {
  std::string image;
  ShearResult result;
};

// Runs the job to the end, saving and restoring at `cut` shear steps when cut > 0.
ShearRun RunShear(const JobParams& job, std::int64_t cut) {
  auto s = testing::StartShear(job);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  bool done = false;
  if (cut > 0) {
    EXPECT_TRUE(s->Advance(cut, &done).ok());
    EXPECT_FALSE(done);
    EXPECT_EQ(s->cycles_discarded(), -1) << "the cut should fall inside the discarded cycles";
    auto loaded = Shear::Load(s->Save());
    EXPECT_TRUE(loaded.ok()) << loaded.status().ToString();
    EXPECT_EQ(loaded->Save(), s->Save());
    s = std::move(loaded);
  }
  while (!done) EXPECT_TRUE(s->Advance(777, &done).ok());
  return {s->Save(), s->Measurements()};
}

TEST(SteadyShear, ARestoreMidDiscardMakesTheSameDecision) {
  const JobParams job = AutoJob();
  const std::int64_t spc = ShearStepsPerCycle(job);
  const ShearRun whole = RunShear(job, 0);
  const int n = whole.result.cycles_discarded;
  EXPECT_GE(n, 4);
  EXPECT_LE(n, 8);
  EXPECT_EQ(whole.result.cycles.size(), 2u);
  // Inside a cycle before the decision, and exactly at the boundary before a test has run.
  for (const std::int64_t cut : {spc * (n - 1) + spc / 3, spc * n}) {
    const ShearRun resumed = RunShear(job, cut);
    EXPECT_EQ(resumed.image, whole.image) << "cut at " << cut;
    EXPECT_EQ(resumed.result.cycles_discarded, n);
    EXPECT_EQ(resumed.result.steady_t_storage, whole.result.steady_t_storage);
  }
  // t = 0 where the averaged cycles begin.
  const std::size_t first = static_cast<std::size_t>(n) * 16;
  EXPECT_EQ(whole.result.samples.at(first).t, 0.0);
  EXPECT_LT(whole.result.samples.at(first - 1).t, 0.0);
}

TEST(SteadyShear, AnAutoJobMeasuresWhatTheFixedJobOfItsChoiceMeasures) {
  JobParams job = AutoJob();
  const ShearRun automatic = RunShear(job, 0);
  job.shear.steady.on = false;
  job.shear.cycles_discard = automatic.result.cycles_discarded;
  const ShearRun fixed = RunShear(job, 0);
  ASSERT_EQ(fixed.result.cycles.size(), automatic.result.cycles.size());
  for (std::size_t c = 0; c < fixed.result.cycles.size(); ++c) {
    EXPECT_EQ(fixed.result.cycles[c].storage_modulus, automatic.result.cycles[c].storage_modulus);
    EXPECT_EQ(fixed.result.cycles[c].loss_modulus, automatic.result.cycles[c].loss_modulus);
  }
  ASSERT_EQ(fixed.result.samples.size(), automatic.result.samples.size());
  for (std::size_t k = 0; k < fixed.result.samples.size(); ++k) {
    ASSERT_EQ(fixed.result.samples[k].t, automatic.result.samples[k].t) << k;
  }
  EXPECT_EQ(fixed.result.b_strain_zero, automatic.result.b_strain_zero);
  ASSERT_EQ(fixed.result.snapshots.size(), automatic.result.snapshots.size());
  EXPECT_EQ(fixed.result.snapshots.back().x, automatic.result.snapshots.back().x);
}

TEST(SteadyShear, ALongTransientIsCutAtTheMaximum) {
  JobParams job = AutoJob();
  job.shear.steady = {true, 4, 4};
  const ShearRun r = RunShear(job, 0);
  EXPECT_EQ(r.result.cycles_discarded, 4);
  EXPECT_EQ(r.result.cycles.size(), 2u);
}

}  // namespace
}  // namespace dem
