#include "fleetmpc/fleet/pair_costs.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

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

// The pair kernels run for every pair, stage and GMRES product: plain loops on the raw state
// (x.data() is contiguous: InnerStride<1>) rather than Eigen segments of a dynamic Ref.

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

void PairwiseSigmoidCost::addGradientKernel(double, const double* xs, const double*, double* g,
                                            double*) const {
  for (const DronePair& q : pairs_->pairs) {
    const int oi = pairs_->x_offsets[q.i], oj = pairs_->x_offsets[q.j];
    const double ex = xs[oi] - xs[oj], ey = xs[oi + 1] - xs[oj + 1], ez = xs[oi + 2] - xs[oj + 2];
    const double r2 = ex * ex + ey * ey + ez * ez;
    if (r2 > cutoff2_) continue;
    double v, dv;
    sigmoidOfSquaredDistance(params_, r2, &v, &dv);
    const double k = 2.0 * dv;  // d|e|^2/dp_i = 2 e
    g[oi] += k * ex;
    g[oi + 1] += k * ey;
    g[oi + 2] += k * ez;
    g[oj] -= k * ex;
    g[oj + 1] -= k * ey;
    g[oj + 2] -= k * ez;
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

void PairRotationBiasCost::nextCall() const {
  const std::size_t m = pairs_->x_offsets.size();
  if (stamp_.size() != m) {
    cos_.assign(m, 1.0);
    sin_.assign(m, 0.0);
    stamp_.assign(m, 0u);
    call_ = 0;
  }
  if (++call_ == 0) {  // wrapped: forget every stamp
    std::fill(stamp_.begin(), stamp_.end(), 0u);
    call_ = 1;
  }
}

void PairRotationBiasCost::cacheYaw(const double* x, int i) const {
  if (stamp_[i] == call_) return;
  stamp_[i] = call_;
  const double psi = x[pairs_->x_offsets[i] + kPsi];
  cos_[i] = std::cos(psi);
  sin_[i] = std::sin(psi);
}

bool PairRotationBiasCost::geometry(const double* xs, const DronePair& q, PairGeometry* g) const {
  g->oi = pairs_->x_offsets[q.i];
  g->oj = pairs_->x_offsets[q.j];
  const int oi = g->oi, oj = g->oj;
  g->ex = xs[oi] - xs[oj];
  g->ey = xs[oi + 1] - xs[oj + 1];
  g->ez = xs[oi + 2] - xs[oj + 2];
  g->r2 = g->ex * g->ex + g->ey * g->ey + g->ez * g->ez;
  if (g->r2 > cutoff2_) return false;
  cacheYaw(xs, q.i);
  cacheYaw(xs, q.j);
  // World-frame velocities w = R(psi) (vx, vy).
  g->ci = cos_[q.i];
  g->si = sin_[q.i];
  g->cj = cos_[q.j];
  g->sj = sin_[q.j];
  g->wix = xs[oi + kVx] * g->ci - xs[oi + kVy] * g->si;
  g->wiy = xs[oi + kVx] * g->si + xs[oi + kVy] * g->ci;
  g->wjx = xs[oj + kVx] * g->cj - xs[oj + kVy] * g->sj;
  g->wjy = xs[oj + kVx] * g->sj + xs[oj + kVy] * g->cj;
  return true;
}

double PairRotationBiasCost::value(double, ConstVecRef x, ConstVecRef) const {
  double sum = 0.0;
  nextCall();
  PairGeometry p;
  for (const DronePair& q : pairs_->pairs) {
    if (!geometry(x.data(), q, &p)) continue;
    double s, ds;
    sigmoidOfSquaredDistance(shape_, p.r2, &s, &ds);
    sum -= beta_ * s * (p.ex * (p.wiy - p.wjy) - p.ey * (p.wix - p.wjx));
  }
  return sum;
}

void PairRotationBiasCost::addGradientKernel(double, const double* x, const double*, double* g,
                                             double*) const {
  nextCall();
  PairGeometry p;
  for (const DronePair& q : pairs_->pairs) {
    if (!geometry(x, q, &p)) continue;
    const int oi = p.oi, oj = p.oj;
    const double ex = p.ex, ey = p.ey, ez = p.ez, r2 = p.r2;
    const double ci = p.ci, si = p.si, cj = p.cj, sj = p.sj;
    const double wix = p.wix, wiy = p.wiy, wjx = p.wjx, wjy = p.wjy;
    const double edx = wix - wjx, edy = wiy - wjy;
    double s, ds;
    sigmoidOfSquaredDistance(shape_, r2, &s, &ds);
    const double cross = ex * edy - ey * edx;
    // d/de: through sigma (3-D) and through the cross product (x, y).
    const double k = -beta_ * cross * 2.0 * ds, bs = beta_ * s;
    const double gex = k * ex - bs * edy, gey = k * ey + bs * edx, gez = k * ez;
    g[oi] += gex;
    g[oi + 1] += gey;
    g[oi + 2] += gez;
    g[oj] -= gex;
    g[oj + 1] -= gey;
    g[oj + 2] -= gez;
    // d/d(w_i - w_j) = -beta s (-e_y, e_x), into psi, vx, vy through w = R(psi) v.
    const double gwx = bs * ey, gwy = -bs * ex;
    g[oi + kVx] += gwx * ci + gwy * si;
    g[oi + kVy] += -gwx * si + gwy * ci;
    g[oi + kPsi] += -gwx * wiy + gwy * wix;
    g[oj + kVx] -= gwx * cj + gwy * sj;
    g[oj + kVy] -= -gwx * sj + gwy * cj;
    g[oj + kPsi] -= -gwx * wjy + gwy * wjx;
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
