#include "fleetmpc/core/batch_math.hpp"

#include <cmath>

#if FLEETMPC_HAVE_LIBMVEC && defined(__AVX2__)
#include <immintrin.h>
// glibc's vector exp (libmvec), 4 lanes with AVX2: the vector ABI name of exp for __m256d.
extern "C" __m256d _ZGVdN4v_exp(__m256d x);
extern "C" __m256d _ZGVdN4v_sin(__m256d x);
extern "C" __m256d _ZGVdN4v_cos(__m256d x);
#define FLEETMPC_LOGISTIC_AVX2 1
#endif

namespace fleetmpc {

#if FLEETMPC_LOGISTIC_AVX2

namespace {

// logisticOfSquaredDistance on four lanes: z = exp(-|s|), 1 / (1 + z) and z / (1 + z), swapped
// where s < 0.
inline void logistic4(__m256d s, double* sigma, double* one_minus) {
  const __m256d sign = _mm256_set1_pd(-0.0);
  const __m256d z = _ZGVdN4v_exp(_mm256_or_pd(s, sign));  // -|s|
  const __m256d inv = _mm256_div_pd(_mm256_set1_pd(1.0), _mm256_add_pd(_mm256_set1_pd(1.0), z));
  const __m256d zinv = _mm256_mul_pd(z, inv);
  const __m256d nonneg = _mm256_cmp_pd(s, _mm256_setzero_pd(), _CMP_GE_OQ);
  _mm256_storeu_pd(sigma, _mm256_blendv_pd(zinv, inv, nonneg));
  _mm256_storeu_pd(one_minus, _mm256_blendv_pd(inv, zinv, nonneg));
}

// The first `lanes` (1..3) of four lanes: a tail's load and store mask (masked-off lanes load 0).
inline __m256i tailMask(int lanes) {
  return _mm256_cmpgt_epi64(_mm256_set1_epi64x(lanes), _mm256_setr_epi64x(0, 1, 2, 3));
}

}  // namespace

void logisticBatch(const double* s, double* sigma, double* one_minus, int n) {
  int k = 0;
  for (; k + 4 <= n; k += 4) logistic4(_mm256_loadu_pd(s + k), sigma + k, one_minus + k);
  if (k < n) {  // the tail through the same vector exp, so a value never depends on its lane
    const __m256i mask = tailMask(n - k);
    alignas(32) double gp[4], op[4];
    logistic4(_mm256_maskload_pd(s + k, mask), gp, op);
    _mm256_maskstore_pd(sigma + k, mask, _mm256_load_pd(gp));
    _mm256_maskstore_pd(one_minus + k, mask, _mm256_load_pd(op));
  }
}

void sinCosBatch(const double* angle, double* s, double* c, int n) {
  int k = 0;
  for (; k + 4 <= n; k += 4) {
    const __m256d a = _mm256_loadu_pd(angle + k);
    _mm256_storeu_pd(s + k, _ZGVdN4v_sin(a));
    _mm256_storeu_pd(c + k, _ZGVdN4v_cos(a));
  }
  if (k < n) {  // masked: no copy loops (GCC made them memcpy calls)
    const __m256i mask = tailMask(n - k);
    const __m256d a = _mm256_maskload_pd(angle + k, mask);
    _mm256_maskstore_pd(s + k, mask, _ZGVdN4v_sin(a));
    _mm256_maskstore_pd(c + k, mask, _ZGVdN4v_cos(a));
  }
}

// exp(x) for x <= 0 on four lanes without a table: x = n ln 2 + r, |r| <= ln 2 / 2, exp(r) by
// its Taylor polynomial of degree 13 (truncation below 5e-18 relative) in Estrin's scheme, times
// 2^n built in the exponent bits. libmvec's exp looks 2^(j/2^k) up in an 8 kB table with a gather,
// which missed the first-level cache on most calls inside a solver update (callgrind's cache
// simulation: 40 misses per horizon pass of the map term). x below -708 is taken as -708
// (3.3e-308 instead of a subnormal or 0: the logistic's slope is then 0 to within 1e-300);
// NaN stays NaN.
inline __m256d expOfNonPositive4(__m256d x) {
  x = _mm256_max_pd(_mm256_set1_pd(-708.0), x);                // the second operand where NaN
  const __m256d shifter = _mm256_set1_pd(6755399441055744.0);  // 1.5 2^52: rounds to integers
  const __m256d t = _mm256_fmadd_pd(x, _mm256_set1_pd(1.4426950408889634), shifter);  // log2(e)
  const __m256d n = _mm256_sub_pd(t, shifter);
  __m256d r = _mm256_fnmadd_pd(n, _mm256_set1_pd(6.93147180369123816490e-01), x);  // ln 2 high
  r = _mm256_fnmadd_pd(n, _mm256_set1_pd(1.90821492927058770002e-10), r);          // ln 2 low
  const auto c = [](double v) { return _mm256_set1_pd(v); };
  const __m256d q0 = _mm256_fmadd_pd(c(1.0), r, c(1.0));
  const __m256d q1 = _mm256_fmadd_pd(c(1.0 / 6), r, c(1.0 / 2));
  const __m256d q2 = _mm256_fmadd_pd(c(1.0 / 120), r, c(1.0 / 24));
  const __m256d q3 = _mm256_fmadd_pd(c(1.0 / 5040), r, c(1.0 / 720));
  const __m256d q4 = _mm256_fmadd_pd(c(1.0 / 362880), r, c(1.0 / 40320));
  const __m256d q5 = _mm256_fmadd_pd(c(1.0 / 39916800), r, c(1.0 / 3628800));
  const __m256d q6 = _mm256_fmadd_pd(c(1.0 / 6227020800.0), r, c(1.0 / 479001600));
  const __m256d r2 = _mm256_mul_pd(r, r), r4 = _mm256_mul_pd(r2, r2);
  const __m256d s0 = _mm256_fmadd_pd(q1, r2, q0), s1 = _mm256_fmadd_pd(q3, r2, q2);
  const __m256d s2 = _mm256_fmadd_pd(q5, r2, q4);
  const __m256d t0 = _mm256_fmadd_pd(s1, r4, s0), t1 = _mm256_fmadd_pd(q6, r4, s2);
  const __m256d p = _mm256_fmadd_pd(t1, _mm256_mul_pd(r4, r4), t0);
  // 2^n: n + 1023 in the exponent field; t holds n in its low mantissa bits.
  const __m256i scale =
      _mm256_slli_epi64(_mm256_add_epi64(_mm256_castpd_si256(t), _mm256_set1_epi64x(1023)), 52);
  return _mm256_mul_pd(p, _mm256_castsi256_pd(scale));
}

__m256d logisticSlope4(__m256d s, __m256d* tanh_half) {
  const __m256d sign = _mm256_set1_pd(-0.0);
  const __m256d z = expOfNonPositive4(_mm256_or_pd(s, sign));  // -|s|
  const __m256d one = _mm256_set1_pd(1.0);
  const __m256d inv = _mm256_div_pd(one, _mm256_add_pd(one, z));
  // tanh(|s| / 2) = (1 - z) / (1 + z), with the sign of s.
  *tanh_half = _mm256_or_pd(_mm256_mul_pd(_mm256_sub_pd(one, z), inv), _mm256_and_pd(s, sign));
  return _mm256_mul_pd(inv, _mm256_mul_pd(z, inv));
}

bool batchMathIsVectorised() {
  return true;
}

#else

void logisticBatch(const double* s, double* sigma, double* one_minus, int n) {
  for (int k = 0; k < n; ++k) {
    const double z = std::exp(-std::abs(s[k]));
    const double inv = 1.0 / (1.0 + z);
    sigma[k] = s[k] >= 0.0 ? inv : z * inv;
    one_minus[k] = s[k] >= 0.0 ? z * inv : inv;
  }
}

void sinCosBatch(const double* angle, double* s, double* c, int n) {
  for (int k = 0; k < n; ++k) {
    s[k] = std::sin(angle[k]);
    c[k] = std::cos(angle[k]);
  }
}

#if defined(__AVX2__)
__m256d logisticSlope4(__m256d s, __m256d* tanh_half) {
  alignas(32) double v[4], th[4];
  _mm256_store_pd(v, s);
  for (int l = 0; l < 4; ++l) {
    const double z = std::exp(-std::abs(v[l]));
    const double inv = 1.0 / (1.0 + z);
    th[l] = std::copysign((1.0 - z) * inv, v[l]);
    v[l] = inv * (z * inv);
  }
  *tanh_half = _mm256_load_pd(th);
  return _mm256_load_pd(v);
}
#endif

bool batchMathIsVectorised() {
  return false;
}

#endif

#if defined(__AVX2__)
__m256d logisticSlope4(__m256d s) {
  __m256d unused;  // the same exp and division; tanh(s / 2) costs two more operations
  return logisticSlope4(s, &unused);
}
#endif

}  // namespace fleetmpc
