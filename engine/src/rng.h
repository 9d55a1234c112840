// A portable, seedable random number generator (xoshiro256**, seeded by SplitMix64).
//
// The standard library's distributions differ between implementations; these do not, so the
// same seed gives the same packing on every machine. The whole state is four words and can be
// saved in a checkpoint.
#pragma once

#include <array>
#include <cstdint>

namespace dem {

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

}  // namespace dem
