// Portable, seedable random numbers: the same seed gives the same numbers on every machine and
// standard library (whose distributions differ between implementations).
//
//   SplitMix64  a 64-bit counter-based generator; seeds the others.
//   Rng         xoshiro256** seeded by SplitMix64; its whole state is four words, saved in
//               checkpoints. The engine places grains with it.
//   Normal      standard normal deviates, Box-Muller on SplitMix64 (cos, then the spare sin).
#pragma once

#include <array>
#include <cstdint>

namespace base {

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t Next();
  double Uniform();  // [0, 1), 53 random bits

 private:
  std::uint64_t state_;
};

class Rng {
 public:
  explicit Rng(std::uint64_t seed = 1);
  std::uint64_t Next();
  double Uniform();                      // [0, 1), 53 random bits
  double Uniform(double lo, double hi);  // [lo, hi)
  std::array<std::uint64_t, 4> state() const { return s_; }
  void set_state(const std::array<std::uint64_t, 4>& s) { s_ = s; }

 private:
  std::array<std::uint64_t, 4> s_;
};

class Normal {
 public:
  explicit Normal(std::uint64_t seed) : bits_(seed) {}
  double operator()();

 private:
  SplitMix64 bits_;
  double spare_ = 0;
  bool has_spare_ = false;
};

}  // namespace base
