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

bool batchMathIsVectorised() {
  return false;
}

#endif

}  // namespace fleetmpc
