// Sine and cosine of a few angles at once, without libm calls: Cody-Waite reduction to
// [-pi/4, pi/4] and the fdlibm minimax polynomials (error within 1 ulp of the kernels, checked
// against std::sin / std::cos in tests). Forward kinematics spends a fifth of its time in sincos.
#pragma once

#include <cmath>

namespace armada::detail {

/// s[i] = sin(x[i]), c[i] = cos(x[i]) for i < N. Angles beyond 1e5 rad fall back to libm.
template <int N>
inline void sincos_batch(const double* x, double* s, double* c) {
  constexpr double kTwoOverPi = 6.36619772367581382433e-01;
  constexpr double kPio2Hi = 1.57079632673412561417e+00;   // first 33 bits of pi/2
  constexpr double kPio2Lo = 6.07710050650619224932e-11;   // pi/2 - kPio2Hi
  constexpr double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                   S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                   S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
  constexpr double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                   C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                   C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
  for (int i = 0; i < N; ++i) {
    const double xi = x[i];
    if (!(std::abs(xi) < 1e5)) {
      s[i] = std::sin(xi);
      c[i] = std::cos(xi);
      continue;
    }
    const double k = std::nearbyint(xi * kTwoOverPi);
    const double r = (xi - k * kPio2Hi) - k * kPio2Lo;
    const double z = r * r;
    const double sr = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    const double cr = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    const int q = static_cast<int>(static_cast<long long>(k) & 3);
    s[i] = q == 0 ? sr : (q == 1 ? cr : (q == 2 ? -sr : -cr));
    c[i] = q == 0 ? cr : (q == 1 ? -sr : (q == 2 ? -cr : sr));
  }
}

}  // namespace armada::detail
