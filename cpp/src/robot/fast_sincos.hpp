// Sine and cosine of many angles at once, without libm calls: Cody-Waite reduction to
// [-pi/4, pi/4] and the fdlibm minimax polynomials (error within 1 ulp of the kernels, checked
// against std::sin / std::cos in tests). The kernel is branch-free so that a loop over an array
// compiles to vector code (eight angles per AVX-512 instruction); forward kinematics spends a
// fifth of its time in sincos when it is computed one angle at a time.
#pragma once

#include <cmath>

namespace armada::detail {

/// Beyond this magnitude (and for non-finite angles) the reduction loses accuracy; such angles
/// are recomputed with libm.
constexpr double kSincosReductionLimit = 1e5;

/// s = sin(x), c = cos(x) for |x| < kSincosReductionLimit (other inputs give garbage, which
/// sincos_array replaces).
inline void sincos_kernel(double x, double& s, double& c) {
  constexpr double kTwoOverPi = 6.36619772367581382433e-01;
  constexpr double kPio2Hi = 1.57079632673412561417e+00;  // first 33 bits of pi/2
  constexpr double kPio2Lo = 6.07710050650619224932e-11;  // pi/2 - kPio2Hi
  // Adding and subtracting 1.5 * 2^52 rounds to the nearest integer (ties to even) in the
  // current rounding mode, exactly for |x * 2/pi| < 2^51, with plain vector adds.
  constexpr double kRound = 6755399441055744.0;
  constexpr double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                   S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                   S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
  constexpr double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                   C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                   C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
  const double xc = std::abs(x) < kSincosReductionLimit ? x : 0.0;  // keeps the conversion defined
  const double k = (xc * kTwoOverPi + kRound) - kRound;
  const double r = (xc - k * kPio2Hi) - k * kPio2Lo;
  const double z = r * r;
  const double sr = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
  const double cr = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
  // Quadrant q = k mod 4: odd quadrants swap sine and cosine; q = 2, 3 negate the sine and
  // q = 1, 2 the cosine.
  const int q = static_cast<int>(k) & 3;
  const bool swap = (q & 1) != 0;
  const double sv = swap ? cr : sr, cv = swap ? sr : cr;
  s = (q & 2) ? -sv : sv;
  c = ((q + 1) & 2) ? -cv : cv;
}

/// s[i] = sin(x[i]), c[i] = cos(x[i]) for i < n. Angles beyond 1e5 rad (and NaN, inf) fall back
/// to libm.
inline void sincos_array(const double* x, double* s, double* c, int n) {
  int any_large = 0;  // an int: GCC does not vectorize a bool reduction
#pragma omp simd reduction(| : any_large)
  for (int i = 0; i < n; ++i) {
    sincos_kernel(x[i], s[i], c[i]);
    any_large |= !(std::abs(x[i]) < kSincosReductionLimit);
  }
  if (!any_large) return;
  for (int i = 0; i < n; ++i) {
    if (!(std::abs(x[i]) < kSincosReductionLimit)) {
      s[i] = std::sin(x[i]);
      c[i] = std::cos(x[i]);
    }
  }
}

/// sincos_array for a fixed count.
template <int N>
inline void sincos_batch(const double* x, double* s, double* c) {
  sincos_array(x, s, c, N);
}

}  // namespace armada::detail
