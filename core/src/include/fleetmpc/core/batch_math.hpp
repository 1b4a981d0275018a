#pragma once
#include <cmath>
/// Elementwise math over short arrays for the hot loops: in an x86-64-v3 (AVX2) build with
/// glibc's vector math library (libmvec), four lanes per call of its vector functions (within
/// 4 ulp of the scalar ones), else the scalar <cmath> functions one by one. A value never depends
/// on its position in the array (tails go through the same vector call).

namespace fleetmpc {

/// The logistic factor of eq. (13) for n points from their exponents s_k = a (d^2 - r2_k):
/// sigma_k = 1 / (1 + exp(-s_k)) and one_minus_k = 1 - sigma_k, without overflow on either side
/// (logisticOfSquaredDistance for a batch; the exponential was 40 % of a fleet pair's cost).
void logisticBatch(const double* s, double* sigma, double* one_minus, int n);

/// s_k = sin(angle_k), c_k = cos(angle_k) for n angles (the yaw rotations of a fleet's drones at
/// one stage; glibc's scalar sincos cost about 100 instructions per drone and stage).
void sinCosBatch(const double* angle, double* s, double* c, int n);

/// Whether the two above use libmvec in this build.
bool batchMathIsVectorised();

/// *s = sin(x), *c = cos(x) inline, within 1 ulp of the correctly rounded values for |x| <= 1e5
/// (outside, and for NaN, std::sin and std::cos): one drone's yaw per stage, where glibc's
/// scalar calls cost about 75 of a roll-out's 630 instructions per stage. Reduction by pi/2 in
/// three parts (Cody-Waite; k pi/2's first part exact for |k| < 2^20) and fdlibm's kernels on
/// [-pi/4, pi/4] (k_sin.c, k_cos.c: minimax polynomials, error below 2^-58 there).
inline void sinCos(double x, double* s, double* c) {
  if (!(std::fabs(x) <= 1e5)) {
    *s = std::sin(x);
    *c = std::cos(x);
    return;
  }
  constexpr double kTwoOverPi = 6.36619772367581382433e-01;
  constexpr double kPio2a = 1.57079632673412561417e+00;  // first 33 bits of pi/2
  constexpr double kPio2b = 6.07710050630396597660e-11;  // next 33 bits
  constexpr double kPio2c = 2.02226624879595063154e-21;  // the rest
  // Round to nearest by the 1.5 2^52 shift (no libm call where SSE4.1's round is missing).
  constexpr double kShift = 6755399441055744.0;
  const double k = (x * kTwoOverPi + kShift) - kShift;
  const double r = ((x - k * kPio2a) - k * kPio2b) - k * kPio2c;
  const double z = r * r;
  const double sin_r =
      r + r * z *
              (-1.66666666666666324348e-01 +
               z * (8.33333333332248946124e-03 +
                    z * (-1.98412698298579493134e-04 +
                         z * (2.75573137070700676789e-06 + z * (-2.50507602534068634195e-08 +
                                                                z * 1.58969099521155010221e-10)))));
  const double w = z * z;
  const double q = z * (4.16666666666666019037e-02 +
                        z * (-1.38888888888741095749e-03 + z * 2.48015872894767294178e-05)) +
                   w * w *
                       (-2.75573143513906633035e-07 +
                        z * (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11));
  const double hz = 0.5 * z, one_minus = 1.0 - hz;
  const double cos_r = one_minus + (((1.0 - one_minus) - hz) + z * q);
  switch (static_cast<long long>(k) & 3) {
    case 0:
      *s = sin_r;
      *c = cos_r;
      break;
    case 1:
      *s = cos_r;
      *c = -sin_r;
      break;
    case 2:
      *s = -sin_r;
      *c = -cos_r;
      break;
    default:
      *s = -cos_r;
      *c = sin_r;
      break;
  }
}

}  // namespace fleetmpc

#if defined(__AVX2__)
#include <immintrin.h>

namespace fleetmpc {

/// sigma (1 - sigma) at four exponents s, the logistic's slope in eq. (13)'s gradient, for
/// kernels that keep their points in registers: z / (1 + z)^2 with z = exp(-|s|), even in s, so
/// no select (logisticBatch's sigma * one_minus to rounding). libmvec's exp where
/// batchMathIsVectorised(), else the scalar one lane by lane.
__m256d logisticSlope4(__m256d s);
/// logisticSlope4 and, into *tanh_half, tanh(s / 2) = 1 - 2 (1 - sigma) = sigma - (1 - sigma)
/// (the slope's own derivative is slope * -tanh(s / 2)), from the same exp.
__m256d logisticSlope4(__m256d s, __m256d* tanh_half);

}  // namespace fleetmpc
#endif
