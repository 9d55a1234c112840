// The AVX2 build of the force kernel's text (pair_kernel_avx2.cpp), for pair_kernel.cpp to
// dispatch to; only where the CPU has AVX2. Each does what its namesake in pair_kernel.h does.
#pragma once

#include <cstddef>

#include "pair_kernel.h"

namespace dem::kernel::avx2 {

template <bool kFriction>
void Touch(const PairView& v, std::size_t k0, std::size_t k1, TouchBlock* b);
template <bool kFriction, bool kKeep, Normal kNormal>
void LawAdd(const ContactParams& contact, double dt, const LawView& v, TouchBlock* b);
double Integrate(double dt, const Grains& g);

}  // namespace dem::kernel::avx2
