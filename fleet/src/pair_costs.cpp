#include "fleetmpc/fleet/pair_costs.hpp"

#include "fleetmpc/core/batch_math.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace fleetmpc {

void PairSet::setAllPairs() {
  const int m = static_cast<int>(x_offsets.size());
  pairs.clear();
  pairs.reserve(static_cast<std::size_t>(m) * (m - 1) / 2);
  for (int i = 0; i < m; ++i) {
    for (int j = i + 1; j < m; ++j) pairs.push_back({i, j});
  }
}

PairwiseSigmoidCost::PairwiseSigmoidCost(std::shared_ptr<const PairSet> pairs,
                                         const SigmoidParams& params)
    : pairs_(std::move(pairs)), params_(params) {
  params_.validate();
  if (!pairs_) throw std::invalid_argument("PairwiseSigmoidCost: no pair set");
  const double rc = sigmoidCutoffDistance(params_);
  cutoff2_ = rc * rc;
}

void PairwiseSigmoidCost::checkSizes(int nx, int) const {
  for (int off : pairs_->x_offsets) requireWithinStage(*this, "x", off, 3, nx);
}

// The pair kernels run for every pair, stage and GMRES product: plain loops on the raw state
// (x.data() is contiguous: InnerStride<1>) rather than Eigen segments of a dynamic Ref.

inline void PairwiseSigmoidCost::addPairGradient(double dv, double ex, double ey, double ez, int oi,
                                                 int oj, double* g) {
  const double k = 2.0 * dv;  // d|e|^2/dp_i = 2 e
  g[oi] += k * ex;
  g[oi + 1] += k * ey;
  g[oi + 2] += k * ez;
  g[oj] -= k * ex;
  g[oj + 1] -= k * ey;
  g[oj + 2] -= k * ez;
}

double PairwiseSigmoidCost::value(double, ConstVecRef x, ConstVecRef) const {
  const double* xs = x.data();
  double sum = 0.0;
  for (const DronePair& q : pairs_->pairs) {
    const double* pi = xs + pairs_->x_offsets[q.i];
    const double* pj = xs + pairs_->x_offsets[q.j];
    const double ex = pi[0] - pj[0], ey = pi[1] - pj[1], ez = pi[2] - pj[2];
    const double r2 = ex * ex + ey * ey + ez * ez;
    if (r2 > cutoff2_) continue;
    double v, dv;
    sigmoidOfSquaredDistance(params_, r2, &v, &dv);
    sum += v;
  }
  return sum;
}

namespace {

// The pairs in reach of one chunk of the pair list, gathered for one batched logisticBatch()
// call: fixed storage on the stack (no heap in an update whatever the fleet size).
struct PairBatch {
  static constexpr int kSize = 64;
  int n = 0;
  int oi[kSize], oj[kSize];
  const DronePair* pair[kSize];
  double ex[kSize], ey[kSize], ez[kSize], r2[kSize], s[kSize], sigma[kSize], one_minus[kSize];

  // Gathers the pairs of [q, end) (at most kSize) within reach2; returns where it stopped.
  const DronePair* gather(const DronePair* q, const DronePair* end, const int* offs,
                          const double* x, double reach2, const SigmoidParams& p) {
    n = 0;
    const double a = p.a, d2 = p.d * p.d;
    const DronePair* stop = end - q > kSize ? q + kSize : end;
    for (; q != stop; ++q) {
      const int i = offs[q->i], j = offs[q->j];
      const double dx = x[i] - x[j], dy = x[i + 1] - x[j + 1], dz = x[i + 2] - x[j + 2];
      const double d = dx * dx + dy * dy + dz * dz;
      if (d > reach2) continue;
      oi[n] = i;
      oj[n] = j;
      pair[n] = q;
      ex[n] = dx;
      ey[n] = dy;
      ez[n] = dz;
      r2[n] = d;
      s[n] = a * (d2 - d);  // logisticOfSquaredDistance's exponent
      ++n;
    }
    logisticBatch(s, sigma, one_minus, n);
    return q;
  }
};

}  // namespace

void PairwiseSigmoidCost::addGradientKernel(double, const double* xs, const double*, double* g,
                                            double*) const {
  // The pair list, the offsets and the parameters in locals: a store into g may alias any double
  // reachable through this, and GCC would reload all of them for every pair.
  const int* offs = pairs_->x_offsets.data();
  const DronePair* const end = pairs_->pairs.data() + pairs_->pairs.size();
  const SigmoidParams params = params_;
  const double slope = -params.a * params.b;  // d(b sigma)/d r2 = -a b sigma (1 - sigma)
  PairBatch batch;
  for (const DronePair* q = pairs_->pairs.data(); q != end;) {
    q = batch.gather(q, end, offs, xs, cutoff2_, params);
    for (int k = 0; k < batch.n; ++k) {
      addPairGradient(slope * batch.sigma[k] * batch.one_minus[k], batch.ex[k], batch.ey[k],
                      batch.ez[k], batch.oi[k], batch.oj[k], g);
    }
  }
}

int PairwiseSigmoidCost::linearizationSize(int count) const {
  const long long m = static_cast<long long>(pairs_->x_offsets.size());
  const long long size = static_cast<long long>(count) * (1 + 11 * (m * (m - 1) / 2));
  return size <= kMaxLinearizationDoubles ? static_cast<int>(size) : 0;
}

// Per stage: the count n of pairs in reach, then per pair its two offsets, c (3) and J (6: xx,
// xy, xz, yy, yz, zz). g = 2 dv e with dv = d(b sigma)/d r2, so J = 2 dv I + 4 dv' e e' with
// dv' = d dv / d r2 = -a (1 - 2 sigma) dv (sigma' = -a sigma (1 - sigma), eq. 13).
void PairwiseSigmoidCost::linearizeOverStages(double, double, const double* xs, int stride,
                                              int count, double* gxs, double* data) const {
  const int* offs = pairs_->x_offsets.data();
  const DronePair* const end = pairs_->pairs.data() + pairs_->pairs.size();
  const SigmoidParams params = params_;
  const double slope = -params.a * params.b;
  const long long m = static_cast<long long>(pairs_->x_offsets.size());
  const long long per_stage = 1 + 11 * (m * (m - 1) / 2);
  // The expansion has room for each distinct pair once (linearizationSize): a set with more
  // (duplicates) would write past it.
  if (static_cast<long long>(pairs_->pairs.size()) > m * (m - 1) / 2) {
    throw std::logic_error("PairwiseSigmoidCost: the pair set has " +
                           std::to_string(pairs_->pairs.size()) + " pairs, more than the " +
                           std::to_string(m * (m - 1) / 2) + " distinct pairs of its " +
                           std::to_string(m) + " drones");
  }
  PairBatch batch;
  for (int st = 0; st < count; ++st) {
    const double* x = xs + static_cast<long long>(st) * stride;
    double* g = gxs + static_cast<long long>(st) * stride;
    double* head = data + st * per_stage;
    double* e = head + 1;
    int n = 0;
    for (const DronePair* q = pairs_->pairs.data(); q != end;) {
      q = batch.gather(q, end, offs, x, cutoff2_, params);
      for (int k = 0; k < batch.n; ++k) {
        const double sig = batch.sigma[k], om = batch.one_minus[k];
        const double dv = slope * sig * om;
        const double ex = batch.ex[k], ey = batch.ey[k], ez = batch.ez[k];
        addPairGradient(dv, ex, ey, ez, batch.oi[k], batch.oj[k], g);
        const double d = 2.0 * dv, w = 4.0 * (-params.a * (om - sig) * dv);
        const double jxx = d + w * ex * ex, jxy = w * ex * ey, jxz = w * ex * ez;
        const double jyy = d + w * ey * ey, jyz = w * ey * ez, jzz = d + w * ez * ez;
        e[0] = batch.oi[k];
        e[1] = batch.oj[k];
        e[2] = d * ex - (jxx * ex + jxy * ey + jxz * ez);  // c = g(e1) - J e1
        e[3] = d * ey - (jxy * ex + jyy * ey + jyz * ez);
        e[4] = d * ez - (jxz * ex + jyz * ey + jzz * ez);
        e[5] = jxx;
        e[6] = jxy;
        e[7] = jxz;
        e[8] = jyy;
        e[9] = jyz;
        e[10] = jzz;
        e += 11;
        ++n;
      }
    }
    head[0] = n;
  }
}

void PairwiseSigmoidCost::addLinearizedGradientOverStages(const double* xs, int stride, int count,
                                                          const double* data, double* gxs) const {
  const long long m = static_cast<long long>(pairs_->x_offsets.size());
  const long long per_stage = 1 + 11 * (m * (m - 1) / 2);
  for (int st = 0; st < count; ++st) {
    const double* __restrict x = xs + static_cast<long long>(st) * stride;
    double* __restrict g = gxs + static_cast<long long>(st) * stride;
    const double* head = data + st * per_stage;
    const int n = static_cast<int>(head[0]);
    const double* e = head + 1;
    for (int k = 0; k < n; ++k, e += 11) {
      const int i = static_cast<int>(e[0]), j = static_cast<int>(e[1]);
      const double ex = x[i] - x[j], ey = x[i + 1] - x[j + 1], ez = x[i + 2] - x[j + 2];
      const double gx = e[2] + e[5] * ex + e[6] * ey + e[7] * ez;
      const double gy = e[3] + e[6] * ex + e[8] * ey + e[9] * ez;
      const double gz = e[4] + e[7] * ex + e[9] * ey + e[10] * ez;
      g[i] += gx;
      g[i + 1] += gy;
      g[i + 2] += gz;
      g[j] -= gx;
      g[j + 1] -= gy;
      g[j + 2] -= gz;
    }
  }
}

namespace {

// Indices inside a VelocityDroneModel block.
constexpr int kPsi = 3, kVx = 4, kVy = 5;

}  // namespace

PairRotationBiasCost::PairRotationBiasCost(std::shared_ptr<const PairSet> pairs,
                                           const SigmoidParams& shape, double beta)
    : pairs_(std::move(pairs)), shape_(shape), beta_(beta) {
  shape_.b = 1.0;
  shape_.validate();
  if (!pairs_) throw std::invalid_argument("PairRotationBiasCost: no pair set");
  if (!(beta >= 0.0) || !std::isfinite(beta)) {
    throw std::invalid_argument("PairRotationBiasCost: beta must be finite and >= 0");
  }
  // |L| <= beta sigma r |w_i - w_j|: below 1e-12 beta per (m^2/s) of r |w_i - w_j| beyond rc.
  const double rc = sigmoidCutoffDistance(shape_);
  cutoff2_ = rc * rc;
}

void PairRotationBiasCost::checkSizes(int nx, int) const {
  for (int off : pairs_->x_offsets) requireWithinStage(*this, "x", off, kVy + 1, nx);
}

void PairRotationBiasCost::nextCall() const {
  const std::size_t m = pairs_->x_offsets.size();
  if (frames_.size() != m) {
    frames_.assign(m, DroneFrame{1.0, 0.0, 0.0, 0.0, 0u});
    call_ = 0;
  }
  if (++call_ == 0) {  // wrapped: forget every stamp
    for (DroneFrame& f : frames_) f.stamp = 0u;
    call_ = 1;
  }
}

inline const PairRotationBiasCost::DroneFrame& PairRotationBiasCost::frame(const double* x,
                                                                           int i) const {
  DroneFrame& f = frames_[i];
  if (f.stamp != call_) {
    f.stamp = call_;
    const double* xi = x + pairs_->x_offsets[i];
    // One sincos call (glibc): with the two stores between them GCC kept cos and sin apart here
    // (callgrind showed both), and the yaw's trig is most of a frame.
    ::sincos(xi[kPsi], &f.s, &f.c);
    f.wx = xi[kVx] * f.c - xi[kVy] * f.s;
    f.wy = xi[kVx] * f.s + xi[kVy] * f.c;
  }
  return f;
}

inline void PairRotationBiasCost::addPairGradient(double beta, double s, double ds,
                                                  const DroneFrame& fi, const DroneFrame& fj,
                                                  double ex, double ey, double ez, int oi, int oj,
                                                  double* g) {
  const double edx = fi.wx - fj.wx, edy = fi.wy - fj.wy;
  const double cross = ex * edy - ey * edx;
  // d/de: through sigma (3-D) and through the cross product (x, y).
  const double k = -beta * cross * 2.0 * ds, bs = beta * s;
  const double gex = k * ex - bs * edy, gey = k * ey + bs * edx, gez = k * ez;
  g[oi] += gex;
  g[oi + 1] += gey;
  g[oi + 2] += gez;
  g[oj] -= gex;
  g[oj + 1] -= gey;
  g[oj + 2] -= gez;
  // d/d(w_i - w_j) = -beta s (-e_y, e_x), into psi, vx, vy through w = R(psi) v.
  const double gwx = bs * ey, gwy = -bs * ex;
  g[oi + kVx] += gwx * fi.c + gwy * fi.s;
  g[oi + kVy] += -gwx * fi.s + gwy * fi.c;
  g[oi + kPsi] += -gwx * fi.wy + gwy * fi.wx;
  g[oj + kVx] -= gwx * fj.c + gwy * fj.s;
  g[oj + kVy] -= -gwx * fj.s + gwy * fj.c;
  g[oj + kPsi] -= -gwx * fj.wy + gwy * fj.wx;
}

double PairRotationBiasCost::value(double, ConstVecRef xv, ConstVecRef) const {
  const double* x = xv.data();
  const int* offs = pairs_->x_offsets.data();
  nextCall();
  double sum = 0.0;
  for (const DronePair& q : pairs_->pairs) {
    const int oi = offs[q.i], oj = offs[q.j];
    const double ex = x[oi] - x[oj], ey = x[oi + 1] - x[oj + 1], ez = x[oi + 2] - x[oj + 2];
    const double r2 = ex * ex + ey * ey + ez * ez;
    if (r2 > cutoff2_) continue;
    const DroneFrame &fi = frame(x, q.i), &fj = frame(x, q.j);
    double s, ds;
    sigmoidOfSquaredDistance(shape_, r2, &s, &ds);
    sum -= beta_ * s * (ex * (fi.wy - fj.wy) - ey * (fi.wx - fj.wx));
  }
  return sum;
}

void PairRotationBiasCost::addGradientKernel(double, const double* x, const double*, double* g,
                                             double*) const {
  nextCall();
  // Locals for what every pair reads (see PairwiseSigmoidCost::addGradientKernel).
  const int* offs = pairs_->x_offsets.data();
  const DronePair* const end = pairs_->pairs.data() + pairs_->pairs.size();
  const SigmoidParams shape = shape_;
  const double cutoff2 = cutoff2_, beta = beta_;
  for (const DronePair* q = pairs_->pairs.data(); q != end; ++q) {
    const int oi = offs[q->i], oj = offs[q->j];
    const double ex = x[oi] - x[oj], ey = x[oi + 1] - x[oj + 1], ez = x[oi + 2] - x[oj + 2];
    const double r2 = ex * ex + ey * ey + ez * ez;
    if (r2 > cutoff2) continue;
    double s, ds;
    sigmoidOfSquaredDistance(shape, r2, &s, &ds);
    addPairGradient(beta, s, ds, frame(x, q->i), frame(x, q->j), ex, ey, ez, oi, oj, g);
  }
}

// ---------------------------------------------------------------- PairAvoidanceCost

PairAvoidanceCost::PairAvoidanceCost(std::shared_ptr<const PairSet> pairs,
                                     const SigmoidParams& params, double beta)
    : sigmoid_(pairs, params), bias_(pairs, params, beta) {
  if (!(beta > 0.0)) {
    throw std::invalid_argument(
        "PairAvoidanceCost: beta must be > 0 (without the bias use "
        "PairwiseSigmoidCost)");
  }
}

void PairAvoidanceCost::checkSizes(int nx, int nu) const {
  sigmoid_.checkSizes(nx, nu);
  bias_.checkSizes(nx, nu);
}

double PairAvoidanceCost::value(double t, ConstVecRef x, ConstVecRef u) const {
  return sigmoid_.value(t, x, u) + bias_.value(t, x, u);
}

void PairAvoidanceCost::addGradientKernel(double, const double* x, const double*, double* g,
                                          double*) const {
  bias_.nextCall();
  const int* offs = sigmoid_.pairs_->x_offsets.data();
  const DronePair* const end = sigmoid_.pairs_->pairs.data() + sigmoid_.pairs_->pairs.size();
  const SigmoidParams params = sigmoid_.params_;
  const double sigmoid_cutoff2 = sigmoid_.cutoff2_, bias_cutoff2 = bias_.cutoff2_;
  const double reach2 = std::max(sigmoid_cutoff2, bias_cutoff2), beta = bias_.beta_;
  PairBatch batch;
  for (const DronePair* q = sigmoid_.pairs_->pairs.data(); q != end;) {
    q = batch.gather(q, end, offs, x, reach2, params);
    for (int k = 0; k < batch.n; ++k) {
      // One exponential for both parts; each part's slope as its own term computes it (at
      // height b, and at height 1: sigma and -a sigma (1 - sigma)).
      const double sigma = batch.sigma[k], one_minus = batch.one_minus[k], r2 = batch.r2[k];
      const double ex = batch.ex[k], ey = batch.ey[k], ez = batch.ez[k];
      const int oi = batch.oi[k], oj = batch.oj[k];
      if (r2 <= sigmoid_cutoff2) {
        PairwiseSigmoidCost::addPairGradient(-params.a * params.b * sigma * one_minus, ex, ey, ez,
                                             oi, oj, g);
      }
      if (r2 <= bias_cutoff2) {
        const DronePair* q_k = batch.pair[k];
        PairRotationBiasCost::addPairGradient(beta, sigma, -params.a * sigma * one_minus,
                                              bias_.frame(x, q_k->i), bias_.frame(x, q_k->j), ex,
                                              ey, ez, oi, oj, g);
      }
    }
  }
}

PairPruner::PairPruner(int drones, double cutoff, double slack)
    : cutoff_(cutoff), slack_(slack), lo_(drones), hi_(drones) {
  if (drones < 0 || !(cutoff > 0.0) || !(slack >= 0.0)) {
    throw std::invalid_argument("PairPruner: drones >= 0, cutoff > 0, slack >= 0");
  }
  entries_.reserve(8 * static_cast<std::size_t>(drones));
}

void PairPruner::findPairs(const Vec& states, int nx, int stages, const std::vector<int>& x_offsets,
                           std::vector<DronePair>* out) {
  const int m = static_cast<int>(x_offsets.size());
  if (m != static_cast<int>(lo_.size())) throw std::logic_error("PairPruner: fleet size changed");
  out->clear();
  // Boxes around each drone's predicted positions, inflated so that two boxes overlap whenever the
  // drones come closer than cutoff + 2 slack along every axis at some pair of stages.
  const double inflate = 0.5 * cutoff_ + slack_, reach = cutoff_ + 2.0 * slack_;
  double cell = cutoff_ + 2.0 * slack_;
  for (int i = 0; i < m; ++i) {
    Vec3 lo = states.segment<3>(x_offsets[i]), hi = lo;
    for (int k = 1; k <= stages; ++k) {
      const Vec3 p = states.segment<3>(k * nx + x_offsets[i]);
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    lo_[i] = lo.array() - inflate;
    hi_[i] = hi.array() + inflate;
    cell = std::max(cell, (hi_[i] - lo_[i]).maxCoeff());
  }
  // With cells at least as large as every box, a box touches at most 2 cells per axis.
  auto coord = [&](double v) {
    const double c = std::floor(v / cell);
    return static_cast<long long>(std::clamp(c, -1048575.0, 1048575.0)) + 1048576;
  };
  auto key = [](long long cx, long long cy, long long cz) { return (cx << 42) | (cy << 21) | cz; };
  entries_.clear();
  for (int i = 0; i < m; ++i) {
    const long long x0 = coord(lo_[i][0]), x1 = coord(hi_[i][0]);
    const long long y0 = coord(lo_[i][1]), y1 = coord(hi_[i][1]);
    const long long z0 = coord(lo_[i][2]), z1 = coord(hi_[i][2]);
    for (long long cx = x0; cx <= x1; ++cx)
      for (long long cy = y0; cy <= y1; ++cy)
        for (long long cz = z0; cz <= z1; ++cz) entries_.push_back({key(cx, cy, cz), i});
  }
  std::sort(entries_.begin(), entries_.end());
  for (std::size_t a = 0; a < entries_.size();) {
    std::size_t b = a;
    while (b < entries_.size() && entries_[b].cell == entries_[a].cell) ++b;
    for (std::size_t p = a; p < b; ++p) {
      for (std::size_t q = p + 1; q < b; ++q) {
        const int i = entries_[p].drone, j = entries_[q].drone;
        const Vec3 ilo = lo_[i].cwiseMax(lo_[j]), ihi = hi_[i].cwiseMin(hi_[j]);
        if ((ilo.array() > ihi.array()).any()) continue;
        // Report each overlapping pair once: in the cell holding its intersection's lower corner.
        if (key(coord(ilo[0]), coord(ilo[1]), coord(ilo[2])) != entries_[a].cell) continue;
        // The term at stage k sees both drones at stage k: keep the pair if they come within
        // cutoff + 2 slack of each other at some stage.
        const int oi = x_offsets[i], oj = x_offsets[j];
        double closest2 = std::numeric_limits<double>::infinity();
        for (int k = 0; k <= stages; ++k) {
          closest2 = std::min(
              closest2,
              (states.segment<3>(k * nx + oi) - states.segment<3>(k * nx + oj)).squaredNorm());
        }
        if (closest2 > reach * reach) continue;
        out->push_back({std::min(i, j), std::max(i, j)});
      }
    }
    a = b;
  }
  std::sort(out->begin(), out->end(), [](const DronePair& x, const DronePair& y) {
    return x.i < y.i || (x.i == y.i && x.j < y.j);
  });
}

}  // namespace fleetmpc
