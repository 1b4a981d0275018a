#pragma once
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
