#include "fleetmpc/mapping/map_avoidance_cost.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "distance_field_lanes.hpp"
#include "fleetmpc/core/batch_math.hpp"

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

template <class F>
void MapAvoidanceCost::forEachChunk(int stride, int count, F&& f) const {
  int index[kChunk + 3];
  int m = 0, group = 0;
  for (int k = 0; k < count; ++k) {
    for (int off : p_offsets_) {
      index[m++] = k * stride + off;
      if (m == kChunk) {
        f(index, m, group);
        group += kChunk / 4;
        m = 0;
      }
    }
  }
  if (m == 0) return;
  for (int l = m; l < ((m + 3) & ~3); ++l) index[l] = index[m - 1];  // whole groups of four
  f(index, m, group);
}

void MapAvoidanceCost::addStateGradientOverStages(double, double, const double* xs, int stride,
                                                  int count, double* gxs) const {
  forEachChunk(stride, count,
               [&](const int* index, int m, int) { addGradientAtPoints(xs, gxs, index, m); });
}

namespace {
// Per group of four points: p (3), g (3), H (6), four lanes each (unaligned loads and stores:
// the caller's buffer need not be 32-byte aligned).
constexpr int kExpansionDoubles = 48;
}  // namespace

int MapAvoidanceCost::linearizationSize(int count) const {
#if FLEETMPC_FIELD_LANES
  if (!DistanceFieldLanes(*field_).usable() || count <= 0) return 0;
  const int points = count * static_cast<int>(p_offsets_.size());
  return kExpansionDoubles * ((points + 3) / 4);
#else
  (void)count;
  return 0;
#endif
}

void MapAvoidanceCost::linearizeOverStages(double, double, const double* xs, int stride, int count,
                                           double* gxs, double* data) const {
  forEachChunk(stride, count, [&](const int* index, int m, int group) {
    addGradientAtPoints(xs, gxs, index, m, data + kExpansionDoubles * group);
  });
}

void MapAvoidanceCost::addLinearizedGradientOverStages(const double* xs, int stride, int count,
                                                       const double* data, double* gxs) const {
  forEachChunk(stride, count, [&](const int* index, int m, int group) {
    addExpansionAtPoints(xs, gxs, index, m, data + kExpansionDoubles * group);
  });
}

namespace {
#if FLEETMPC_FIELD_LANES
// The positions of four points (x, y) of points 0, 2 and 1, 3 by 16-byte loads, unpacked to
// lanes; z by scalar loads.
inline void loadPositions(const double* x, const int* o, __m256d* px, __m256d* py, __m256d* pz) {
  const __m256d xy02 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(x + o[0])),
                                            _mm_loadu_pd(x + o[2]), 1);
  const __m256d xy13 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(x + o[1])),
                                            _mm_loadu_pd(x + o[3]), 1);
  *px = _mm256_unpacklo_pd(xy02, xy13);
  *py = _mm256_unpackhi_pd(xy02, xy13);
  *pz = _mm256_setr_pd(x[o[0] + 2], x[o[1] + 2], x[o[2] + 2], x[o[3] + 2]);
}

// gx[o[q] ..] += (gx, gy, gz) of lane q for the first `lanes` lanes: (x, y) pairs back from
// lanes 0 and 2 in one register, 1 and 3 in the other.
inline void scatterGradients(double* gx, const int* o, int lanes, __m256d kx, __m256d ky,
                             __m256d kz) {
  alignas(32) double z[4];
  _mm256_store_pd(z, kz);
  const __m256d g02 = _mm256_unpacklo_pd(kx, ky), g13 = _mm256_unpackhi_pd(kx, ky);
  const __m128d pair[4] = {_mm256_castpd256_pd128(g02), _mm256_castpd256_pd128(g13),
                           _mm256_extractf128_pd(g02, 1), _mm256_extractf128_pd(g13, 1)};
  for (int q = 0; q < lanes; ++q) {
    double* g = gx + o[q];
    _mm_storeu_pd(g, _mm_add_pd(_mm_loadu_pd(g), pair[q]));
    g[2] += z[q];
  }
}
#endif
}  // namespace

void MapAvoidanceCost::addExpansionAtPoints(const double* x, double* gx, const int* off, int m,
                                            const double* expansion) const {
#if FLEETMPC_FIELD_LANES
  for (int l = 0; l < m; l += 4, expansion += kExpansionDoubles) {
    const auto at = [&](int i) { return _mm256_loadu_pd(expansion + 4 * i); };
    __m256d px, py, pz;
    loadPositions(x, off + l, &px, &py, &pz);
    const __m256d ex = _mm256_sub_pd(px, at(0)), ey = _mm256_sub_pd(py, at(1)),
                  ez = _mm256_sub_pd(pz, at(2));
    // g + H e, H stored as {xx, xy, xz, yy, yz, zz}.
    const __m256d gxl =
        _mm256_fmadd_pd(at(6), ex, _mm256_fmadd_pd(at(7), ey, _mm256_fmadd_pd(at(8), ez, at(3))));
    const __m256d gyl =
        _mm256_fmadd_pd(at(7), ex, _mm256_fmadd_pd(at(9), ey, _mm256_fmadd_pd(at(10), ez, at(4))));
    const __m256d gzl =
        _mm256_fmadd_pd(at(8), ex, _mm256_fmadd_pd(at(10), ey, _mm256_fmadd_pd(at(11), ez, at(5))));
    scatterGradients(gx, off + l, m - l < 4 ? m - l : 4, gxl, gyl, gzl);
  }
#else
  (void)x, (void)gx, (void)off, (void)m, (void)expansion;
  throw std::logic_error("MapAvoidanceCost: no linearisation in this build");
#endif
}

void MapAvoidanceCost::addGradientAtPoints(const double* x, double* gx, const int* off, int m,
                                           double* expansion) const {
  // off[] holds a multiple of four entries, the spare ones repeating the last point: a valid
  // point whose copies are not scattered, so every loop runs whole groups of four.
  if (m <= 0) return;
  const double ab2 = 2.0 * params_.a * params_.b;
  const double a = params_.a, r2 = params_.d * params_.d, cutoff = cutoff_;
#if FLEETMPC_FIELD_LANES
  const DistanceFieldLanes field(*field_);
  if (field.usable()) {
    // Two passes over groups of four points, each short enough for the core to overlap its
    // groups (one pass from position to gradient made each group's chain of field, exp and
    // division a latency the out-of-order window could not hide: +11 % on factory_map):
    // positions to distances and exponents, then logistic slopes to gradients. With an
    // expansion to store, the distance's Hessian too.
    const __m256d va = _mm256_set1_pd(a), vr2 = _mm256_set1_pd(r2), vab2 = _mm256_set1_pd(-ab2),
                  vcut = _mm256_set1_pd(cutoff);
    alignas(32) double d[kChunk], dx[kChunk], dy[kChunk], dz[kChunk], s[kChunk];
    for (int l = 0; l < m; l += 4) {
      __m256d px, py, pz, q[10];
      loadPositions(x, off + l, &px, &py, &pz);
      if (expansion) {
        double* e = expansion + kExpansionDoubles * (l / 4);
        field.queryWithHessian(px, py, pz, q);
        _mm256_storeu_pd(e, px);
        _mm256_storeu_pd(e + 4, py);
        _mm256_storeu_pd(e + 8, pz);
        for (int i = 0; i < 6; ++i) _mm256_storeu_pd(e + 24 + 4 * i, q[4 + i]);  // Hess(dist)
      } else {
        field.query(px, py, pz, &q[0], &q[1], &q[2], &q[3]);
      }
      _mm256_store_pd(d + l, q[0]);
      _mm256_store_pd(dx + l, q[1]);
      _mm256_store_pd(dy + l, q[2]);
      _mm256_store_pd(dz + l, q[3]);
      // The logistic's exponent a (r^2 - dist^2), as logisticOfSquaredDistance.
      _mm256_store_pd(s + l, _mm256_mul_pd(va, _mm256_sub_pd(vr2, _mm256_mul_pd(q[0], q[0]))));
    }
    for (int l = 0; l < m; l += 4) {
      // dJ/dp = k grad(dist), k = dJ/d(dist^2) 2 dist, dJ/d(dist^2) = -a b sigma (1 - sigma);
      // 0 beyond the cut-off.
      const __m256d vd = _mm256_load_pd(d + l), near = _mm256_cmp_pd(vd, vcut, _CMP_LE_OQ);
      const __m256d vs = _mm256_load_pd(s + l);
      __m256d tanh_half;
      const __m256d slope = expansion ? logisticSlope4(vs, &tanh_half) : logisticSlope4(vs);
      const __m256d k = _mm256_and_pd(_mm256_mul_pd(_mm256_mul_pd(vab2, slope), vd), near);
      const __m256d vdx = _mm256_load_pd(dx + l), vdy = _mm256_load_pd(dy + l),
                    vdz = _mm256_load_pd(dz + l);
      const __m256d kx = _mm256_mul_pd(k, vdx), ky = _mm256_mul_pd(k, vdy),
                    kz = _mm256_mul_pd(k, vdz);
      if (expansion) {
        // H = k' grad grad' + k Hess(dist), k' = dk/d(dist) = -2 a b sigma (1 - sigma)
        // (1 + 2 a dist^2 tanh(s / 2)) (the slope's derivative is slope (1 - 2 sigma) ds).
        double* e = expansion + kExpansionDoubles * (l / 4);
        const __m256d two_a_d2 = _mm256_mul_pd(_mm256_add_pd(va, va), _mm256_mul_pd(vd, vd));
        const __m256d kp =
            _mm256_and_pd(_mm256_mul_pd(_mm256_mul_pd(vab2, slope),
                                        _mm256_fmadd_pd(two_a_d2, tanh_half, _mm256_set1_pd(1.0))),
                          near);
        const __m256d grad[3] = {vdx, vdy, vdz};
        _mm256_storeu_pd(e + 12, kx);
        _mm256_storeu_pd(e + 16, ky);
        _mm256_storeu_pd(e + 20, kz);
        static constexpr int kRow[6] = {0, 0, 0, 1, 1, 2}, kCol[6] = {0, 1, 2, 1, 2, 2};
        for (int i = 0; i < 6; ++i) {
          double* h = e + 24 + 4 * i;
          _mm256_storeu_pd(h, _mm256_fmadd_pd(_mm256_mul_pd(kp, grad[kRow[i]]), grad[kCol[i]],
                                              _mm256_mul_pd(k, _mm256_loadu_pd(h))));
        }
      }
      scatterGradients(gx, off + l, m - l < 4 ? m - l : 4, kx, ky, kz);
    }
    return;
  }
#endif
  (void)expansion;  // never asked for here: linearizationSize is 0 without the four-lane field
  // One batched field query and one logisticBatch for the m points (the default-ISA build and
  // fields too large for 32-bit gather indices). No heap: the arrays are on the stack.
  const int padded = (m + 3) & ~3;
  alignas(32) double px[kChunk], py[kChunk], pz[kChunk], d[kChunk], dx[kChunk], dy[kChunk],
      dz[kChunk], s[kChunk], sigma[kChunk], one_minus[kChunk];
  for (int l = 0; l < padded; ++l) {
    px[l] = x[off[l]];
    py[l] = x[off[l] + 1];
    pz[l] = x[off[l] + 2];
  }
  field_->distanceAndGradientBatch(px, py, pz, padded, d, dx, dy, dz);
  for (int l = 0; l < padded; ++l) s[l] = a * (r2 - d[l] * d[l]);  // logisticOfSquaredDistance's
  logisticBatch(s, sigma, one_minus, padded);
  for (int l = 0; l < m; ++l) {
    const double k = d[l] > cutoff ? 0.0 : -ab2 * sigma[l] * one_minus[l] * d[l];
    double* g = gx + off[l];
    g[0] += k * dx[l];
    g[1] += k * dy[l];
    g[2] += k * dz[l];
  }
}

}  // namespace fleetmpc
