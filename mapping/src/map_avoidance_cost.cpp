#include "fleetmpc/mapping/map_avoidance_cost.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "fleetmpc/core/batch_math.hpp"

#if defined(__AVX2__)
#include <immintrin.h>
#define FLEETMPC_MAP_AVX2 1
#endif

namespace fleetmpc {

double requiredFieldDistance(const SigmoidParams& p, double tolerance) {
  p.validate();
  if (!(tolerance > 0.0 && tolerance < p.b)) {
    throw std::invalid_argument("requiredFieldDistance: tolerance must be in (0, b) (got " +
                                std::to_string(tolerance) + ")");
  }
  return sigmoidCutoffDistance(p, tolerance / p.b);  // the pair cut-off's rule, in core
}

MapAvoidanceCost::MapAvoidanceCost(std::vector<int> p_offsets,
                                   std::shared_ptr<const DistanceField> field,
                                   const SigmoidParams& params)
    : p_offsets_(std::move(p_offsets)), field_(std::move(field)), params_(params) {
  params_.validate();
  if (p_offsets_.empty()) {
    throw std::invalid_argument("MapAvoidanceCost: no drone position offsets given");
  }
  for (int off : p_offsets_) {
    if (off < 0) {
      throw std::invalid_argument("MapAvoidanceCost.p_offset must be >= 0 (got " +
                                  std::to_string(off) + ")");
    }
  }
  if (!field_) throw std::invalid_argument("MapAvoidanceCost.field must not be null");
  const double needed = requiredFieldDistance(params_) + std::sqrt(3.0) * field_->resolution();
  if (field_->maxDistance() < needed) {
    throw std::invalid_argument("MapAvoidanceCost: the distance field saturates at " +
                                std::to_string(field_->maxDistance()) + " m but the sigmoid (a = " +
                                std::to_string(params_.a) + ", d = " + std::to_string(params_.d) +
                                ") still acts up to " + std::to_string(needed) +
                                " m; build the field with max_distance >= that");
  }
  cutoff_ = requiredFieldDistance(params_, 1e-12 * params_.b);
  padded_offsets_ = p_offsets_;
  while (padded_offsets_.size() % 4 != 0) padded_offsets_.push_back(p_offsets_.back());
}

void MapAvoidanceCost::checkSizes(int nx, int) const {
  for (int off : p_offsets_) requireWithinStage(*this, "x", off, 3, nx);
}

double MapAvoidanceCost::value(double, ConstVecRef x, ConstVecRef) const {
  double sum = 0.0;
  for (int off : p_offsets_) {
    const double dist = field_->distance(x.segment<3>(off));
    if (dist > cutoff_) continue;
    double v, dv;
    sigmoidOfSquaredDistance(params_, dist * dist, &v, &dv);
    sum += v;
  }
  return sum;
}

void MapAvoidanceCost::addGradientKernel(double, const double* x, const double*, double* gx,
                                         double*) const {
  // dJ/dp = dJ/d(dist^2) 2 dist grad(dist) with
  // dJ/d(dist^2) = -a b sigma (1 - sigma).
  if (p_offsets_.size() > 1) {
    addGradientOfFleet(x, gx);
    return;
  }
  // One drone at one stage (the solver's roll-outs take addStateGradientOverStages; this serves
  // OptimalControlProblem::hamiltonianGradient, the tests and the reference solve): scalar.
  const double* p = x + p_offsets_[0];
  Vec3 grad;
  const double dist = field_->distanceAndGradient(Vec3(p[0], p[1], p[2]), &grad);
  if (dist > cutoff_) return;
  double v, dv;
  sigmoidOfSquaredDistance(params_, dist * dist, &v, &dv);
  const double k = 2.0 * dv * dist;
  double* g = gx + p_offsets_[0];
  g[0] += k * grad[0];
  g[1] += k * grad[1];
  g[2] += k * grad[2];
}

// Out of line, with addGradientAtPoints inlined into it: the 5 kB of stack arrays would cost the
// single drone's path in addGradientKernel a stack probe.
__attribute__((noinline)) void MapAvoidanceCost::addGradientOfFleet(const double* x,
                                                                    double* gx) const {
  const int n = static_cast<int>(p_offsets_.size());
  for (int first = 0; first < n; first += kChunk) {
    addGradientAtPoints(x, gx, padded_offsets_.data() + first, std::min(kChunk, n - first));
  }
}

void MapAvoidanceCost::addStateGradientOverStages(double, double, const double* xs, int stride,
                                                  int count, double* gxs) const {
  // The drones of all stages, chunk by chunk: point (stage k, drone i) at k * stride + offset_i.
  int index[kChunk + 3];
  int m = 0;
  for (int k = 0; k < count; ++k) {
    for (int off : p_offsets_) {
      index[m++] = k * stride + off;
      if (m == kChunk) {
        addGradientAtPoints(xs, gxs, index, m);
        m = 0;
      }
    }
  }
  if (m == 0) return;
  for (int l = m; l < ((m + 3) & ~3); ++l) index[l] = index[m - 1];  // whole groups of four
  addGradientAtPoints(xs, gxs, index, m);
}

void MapAvoidanceCost::addGradientAtPoints(const double* x, double* gx, const int* off,
                                           int m) const {
  // One batched field query and one logisticBatch for the m points, and loops of whole groups of
  // four (off[] holds a multiple of four entries, the spare ones repeating the last point: a
  // valid point whose copies are not scattered) that need no remainder code. No heap: the
  // arrays are on the stack whatever the fleet size.
  if (m <= 0) return;
  const double ab2 = 2.0 * params_.a * params_.b;
  const double a = params_.a, r2 = params_.d * params_.d, cutoff = cutoff_;
  const int padded = (m + 3) & ~3;
  alignas(32) double px[kChunk], py[kChunk], pz[kChunk], d[kChunk], dx[kChunk], dy[kChunk],
      dz[kChunk], s[kChunk], sigma[kChunk], one_minus[kChunk];
#if FLEETMPC_MAP_AVX2
  // The masked form with a zero source: GCC 12 warns that the plain one's is uninitialised.
  const __m256d zero = _mm256_setzero_pd(), all = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
  for (int l = 0; l < padded; l += 4) {
    const __m128i o = _mm_loadu_si128(reinterpret_cast<const __m128i*>(off + l));
    _mm256_store_pd(px + l, _mm256_mask_i32gather_pd(zero, x, o, all, 8));
    _mm256_store_pd(py + l, _mm256_mask_i32gather_pd(zero, x + 1, o, all, 8));
    _mm256_store_pd(pz + l, _mm256_mask_i32gather_pd(zero, x + 2, o, all, 8));
  }
#else
  for (int l = 0; l < padded; ++l) {
    px[l] = x[off[l]];
    py[l] = x[off[l] + 1];
    pz[l] = x[off[l] + 2];
  }
#endif
  field_->distanceAndGradientBatch(px, py, pz, padded, d, dx, dy, dz);
  for (int l = 0; l < padded; ++l) s[l] = a * (r2 - d[l] * d[l]);  // logisticOfSquaredDistance's
  logisticBatch(s, sigma, one_minus, padded);
  // s <- the factor k of the gradient, 0 beyond the cut-off.
#if FLEETMPC_MAP_AVX2
  const __m256d vab2 = _mm256_set1_pd(-ab2), vcut = _mm256_set1_pd(cutoff);
  for (int l = 0; l < padded; l += 4) {
    const __m256d vd = _mm256_load_pd(d + l);
    const __m256d k = _mm256_mul_pd(_mm256_mul_pd(vab2, _mm256_load_pd(sigma + l)),
                                    _mm256_mul_pd(_mm256_load_pd(one_minus + l), vd));
    _mm256_store_pd(s + l, _mm256_and_pd(k, _mm256_cmp_pd(vd, vcut, _CMP_LE_OQ)));
  }
#else
  for (int l = 0; l < padded; ++l) {
    s[l] = d[l] > cutoff ? 0.0 : -ab2 * sigma[l] * one_minus[l] * d[l];
  }
#endif
  for (int l = 0; l < m; ++l) {
    double* g = gx + off[l];
    g[0] += s[l] * dx[l];
    g[1] += s[l] * dy[l];
    g[2] += s[l] * dz[l];
  }
}

}  // namespace fleetmpc
