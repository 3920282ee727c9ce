// FiniteCoordinates: a branch-free accumulator that tells whether any x, y
// or z seen so far is infinite or NaN, for the validation the point loops of
// the augmentations do on every input point (intensity is not checked). It
// tests the float exponent bits, with SSE2 four lanes per row where the
// compiler offers it; the loops throw after the pass, naming the first bad
// point, so the common all-finite case costs a few instructions per point.
#pragma once

#include <cstdint>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace toda::augment {

class FiniteCoordinates {
 public:
  // `row` points at one x, y, z, intensity row.
  void add(const float* row) {
#if defined(__SSE2__)
    const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row));
    const __m128i exponent = _mm_set1_epi32(0x7f800000);
    acc_ = _mm_or_si128(acc_, _mm_cmpeq_epi32(_mm_and_si128(v, exponent), exponent));
#else
    std::uint32_t b[3];
    std::memcpy(b, row, sizeof(b));
    for (const std::uint32_t bits : b) acc_ |= static_cast<std::uint32_t>((bits & 0x7f800000u) == 0x7f800000u);
#endif
  }
  // True when some added row has a non-finite x, y or z.
  bool any_bad() const {
#if defined(__SSE2__)
    return (_mm_movemask_ps(_mm_castsi128_ps(acc_)) & 0x7) != 0;
#else
    return acc_ != 0;
#endif
  }

 private:
#if defined(__SSE2__)
  __m128i acc_ = _mm_setzero_si128();
#else
  std::uint32_t acc_ = 0;
#endif
};

}  // namespace toda::augment
