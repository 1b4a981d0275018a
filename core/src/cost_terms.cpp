#include "fleetmpc/core/cost_terms.hpp"

#include "fleetmpc/core/velocity_drone_model.hpp"

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace fleetmpc {

void CostTerm::addStateGradientOverStages(double t0, double dtau, const double* xs, int stride,
                                          int count, double* gxs) const {
  for (int k = 0; k < count; ++k) {
    addGradientKernel(t0 + k * dtau, xs + k * stride, nullptr, gxs + k * stride, nullptr);
  }
}

void CostTerm::linearizeOverStages(double, double, const double*, int, int, double*,
                                   double*) const {
  throw std::logic_error(name() + " has no linearisation (linearizationSize is 0)");
}

void CostTerm::addLinearizedGradientOverStages(const double*, int, int, const double*,
                                               double*) const {
  throw std::logic_error(name() + " has no linearisation (linearizationSize is 0)");
}

namespace {

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

void requireSize(const char* cls, const char* field, ConstVecRef v, Eigen::Index n) {
  if (v.size() != n) {
    throw std::invalid_argument(std::string(cls) + "." + field + " must have " + std::to_string(n) +
                                " entries, got " + std::to_string(v.size()));
  }
}

void requireFiniteNonNegative(const char* cls, const char* field, const Vec& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i]) || v[i] < 0.0) {
      throw std::invalid_argument(std::string(cls) + "." + field + "[" + std::to_string(i) +
                                  "] must be finite and >= 0, got " + num(v[i]));
    }
  }
}

}  // namespace

void requireWithinStage(const CostTerm& term, const char* vector, int offset, int count, int size) {
  if (offset < 0 || count < 0 || offset + count > size) {
    throw std::invalid_argument(term.name() + " uses " + vector + "[" + std::to_string(offset) +
                                ", " + std::to_string(offset + count) + ") but the problem's " +
                                vector + " has " + std::to_string(size) + " entries");
  }
}

// ---------------------------------------------------------------- QuadraticTrackingCost (eq. 4)

QuadraticTrackingCost::QuadraticTrackingCost(int x_offset, int u_offset, const Vec& q, const Vec& r,
                                             const Vec& qf, int yaw_index)
    : x_offset_(x_offset), u_offset_(u_offset), yaw_index_(yaw_index), q_(q), r_(r), qf_(qf) {
  requireSize("QuadraticTrackingCost", "qf", qf, q.size());
  requireFiniteNonNegative("QuadraticTrackingCost", "q", q);
  requireFiniteNonNegative("QuadraticTrackingCost", "r", r);
  requireFiniteNonNegative("QuadraticTrackingCost", "qf", qf);
  if (yaw_index >= q.size()) {
    throw std::invalid_argument("QuadraticTrackingCost.yaw_index out of range: " +
                                std::to_string(yaw_index));
  }
  x_ref_ = Vec::Zero(q.size());
  u_ref_ = Vec::Zero(r.size());
  two_q_ = 2.0 * q_;
  two_r_ = 2.0 * r_;
}

void QuadraticTrackingCost::checkSizes(int nx, int nu) const {
  requireWithinStage(*this, "x", x_offset_, static_cast<int>(q_.size()), nx);
  requireWithinStage(*this, "u", u_offset_, static_cast<int>(r_.size()), nu);
}

bool QuadraticTrackingCost::footprint(int* x_begin, int* x_end, int* u_begin, int* u_end) const {
  *x_begin = x_offset_;
  *x_end = x_offset_ + static_cast<int>(q_.size());
  *u_begin = u_offset_;
  *u_end = u_offset_ + static_cast<int>(r_.size());
  return true;
}

void QuadraticTrackingCost::setTarget(ConstVecRef x_ref) {
  requireSize("QuadraticTrackingCost", "target", x_ref, q_.size());
  if (!x_ref.allFinite())
    throw std::invalid_argument("QuadraticTrackingCost.target must be finite");
  x_ref_ = x_ref;
}

void QuadraticTrackingCost::setInputReference(ConstVecRef u_ref) {
  requireSize("QuadraticTrackingCost", "input_reference", u_ref, r_.size());
  if (!u_ref.allFinite()) {
    throw std::invalid_argument("QuadraticTrackingCost.input_reference must be finite");
  }
  u_ref_ = u_ref;
}

double QuadraticTrackingCost::value(double, ConstVecRef x, ConstVecRef u) const {
  double v = 0.0;
  for (int i = 0; i < q_.size(); ++i) {
    double e = x[x_offset_ + i] - x_ref_[i];
    if (i == yaw_index_) e = wrapAngle(e);
    v += q_[i] * e * e;
  }
  for (int j = 0; j < r_.size(); ++j) {
    const double e = u[u_offset_ + j] - u_ref_[j];
    v += r_[j] * e * e;
  }
  return v;
}

namespace {

// gx += 2 Q e(x), gu += 2 R (u - u*) with the yaw error wrapped. NQ, NR > 0: compile-time sizes
// (the drone's 6 and 4: unrolled, no loop set-up); 0: the run-time sizes nq, nr.
// The outputs never overlap the inputs or each other (restrict: no run-time alias checks, which
// at these sizes cost as much as the arithmetic).
template <int NQ, int NR>
inline void addTrackingGradient(const double* __restrict x, const double* __restrict xr,
                                const double* __restrict q2, int yaw, int nq,
                                const double* __restrict u, const double* __restrict ur,
                                const double* __restrict r2, int nr, double* __restrict gx,
                                double* __restrict gu) {
  const int n_q = NQ > 0 ? NQ : nq, n_r = NR > 0 ? NR : nr;
  if (NQ > 0) {
    // Errors first, the yaw's wrapped in place, then one multiply-add pass: no per-element test
    // of the yaw index, and the passes vectorise (the same arithmetic as below).
    double e[NQ > 0 ? NQ : 1];
    for (int i = 0; i < n_q; ++i) e[i] = x[i] - xr[i];
    if (yaw >= 0) e[yaw] = wrapAngle(e[yaw]);
    for (int i = 0; i < n_q; ++i) gx[i] += q2[i] * e[i];
  } else {
    for (int i = 0; i < n_q; ++i) {
      const double e = x[i] - xr[i];
      gx[i] += q2[i] * (i == yaw ? wrapAngle(e) : e);
    }
  }
  for (int j = 0; j < n_r; ++j) gu[j] += r2[j] * (u[j] - ur[j]);
}

}  // namespace

void QuadraticTrackingCost::addGradientKernel(double, const double* x, const double* u, double* gx,
                                              double* gu) const {
  const int nq = static_cast<int>(q_.size()), nr = static_cast<int>(r_.size());
  if (nq == VelocityDroneModel::kNx && nr == VelocityDroneModel::kNu) {
    addTrackingGradient<VelocityDroneModel::kNx, VelocityDroneModel::kNu>(
        x + x_offset_, x_ref_.data(), two_q_.data(), yaw_index_, nq, u + u_offset_, u_ref_.data(),
        two_r_.data(), nr, gx + x_offset_, gu + u_offset_);
  } else {
    addTrackingGradient<0, 0>(x + x_offset_, x_ref_.data(), two_q_.data(), yaw_index_, nq,
                              u + u_offset_, u_ref_.data(), two_r_.data(), nr, gx + x_offset_,
                              gu + u_offset_);
  }
}

double QuadraticTrackingCost::terminalValue(double, ConstVecRef x) const {
  double v = 0.0;
  for (int i = 0; i < qf_.size(); ++i) {
    double e = x[x_offset_ + i] - x_ref_[i];
    if (i == yaw_index_) e = wrapAngle(e);
    v += qf_[i] * e * e;
  }
  return v;
}

void QuadraticTrackingCost::addTerminalGradient(double, ConstVecRef x, VecRef gx) const {
  for (int i = 0; i < qf_.size(); ++i) {
    double e = x[x_offset_ + i] - x_ref_[i];
    if (i == yaw_index_) e = wrapAngle(e);
    gx[x_offset_ + i] += 2.0 * qf_[i] * e;
  }
}

// ---------------------------------------------------------------- InputBoundCost (eq. 6)

void InputBoundSettings::validate() const {
  if (!(std::isfinite(r_slack) && r_slack > 0.0)) {
    throw std::invalid_argument("InputBoundSettings.r_slack must be finite and > 0, got " +
                                num(r_slack));
  }
  if (!(dummy_floor > 0.0 && dummy_floor < 1.0)) {
    throw std::invalid_argument("InputBoundSettings.dummy_floor must be in (0, 1), got " +
                                num(dummy_floor));
  }
  if (!(std::isfinite(update_margin) && update_margin >= 0.0)) {
    throw std::invalid_argument("InputBoundSettings.update_margin must be finite and >= 0, got " +
                                num(update_margin));
  }
}

InputBoundCost::InputBoundCost(int u_offset, const Vec& umin, const Vec& umax,
                               const InputBoundSettings& s)
    : u_offset_(u_offset), s_(s) {
  s_.validate();
  requireSize("InputBoundCost", "umax", umax, umin.size());
  for (Eigen::Index i = 0; i < umin.size(); ++i) {
    if (!(std::isfinite(umin[i]) && std::isfinite(umax[i]) && umax[i] > umin[i])) {
      throw std::invalid_argument("InputBoundCost: bounds of input " + std::to_string(i) +
                                  " must be finite with umin < umax, got [" + num(umin[i]) + ", " +
                                  num(umax[i]) + "]");
    }
    Bound b;
    b.center = 0.5 * (umax[i] + umin[i]);
    b.rho = 0.5 * (umax[i] - umin[i]);
    b.rho2 = b.rho * b.rho;
    b.e_switch = b.rho * std::sqrt(1.0 - s_.dummy_floor * s_.dummy_floor);
    b.v_switch = s_.dummy_floor * b.rho;
    b.g1 = s_.r_slack * b.e_switch / b.v_switch;
    b.g2 = s_.r_slack * b.rho * b.rho / (b.v_switch * b.v_switch * b.v_switch);
    bounds_.push_back(b);
    if (i < 4) {
      lanes_.center[i] = b.center;
      lanes_.rho2[i] = b.rho2;
      lanes_.e_switch[i] = b.e_switch;
      lanes_.g1[i] = b.g1;
      lanes_.g2[i] = b.g2;
    }
  }
}

namespace {

// The eliminated dummy's cost -r v(u) and its slope (docs/design.md, paper eq. 6).
template <class Bound>
inline void boundValueAndSlope(const Bound& b, double r, double u, double* value, double* slope) {
  const double e = u - b.center;
  const double ae = std::abs(e);
  if (ae <= b.e_switch) {
    const double v = std::sqrt(b.rho2 - e * e);  // the dummy input of C = 0
    *value = -r * v;
    *slope = r * e / v;  // = 2 mu (u - ubar) with mu = r / (2 v)
    return;
  }
  // Second-order Taylor continuation at |e| = e_switch (v = dummy_floor * rho): C2, finite.
  const double de = ae - b.e_switch;
  *value = -r * b.v_switch + b.g1 * de + 0.5 * b.g2 * de * de;
  *slope = std::copysign(b.g1 + b.g2 * de, e);
}

// gu += the slopes; N > 0: compile-time size (the drone's 4 inputs), 0: run-time n.
template <int N, class Bound>
inline void addBoundGradient(const Bound* bounds, int n, double r, const double* u, double* gu) {
  const int m = N > 0 ? N : n;
  for (int i = 0; i < m; ++i) {
    double v, g;
    boundValueAndSlope(bounds[i], r, u[i], &v, &g);
    gu[i] += g;
  }
}

// The slopes of boundValueAndSlope() for four inputs, both branches on every lane: the inner
// one's square root is of max(rho^2 - e^2, 0) and its quotient is discarded where |e| is beyond
// the switch (there v may be 0). With AVX2 one vector per step (GCC keeps the loop scalar and
// branchy: four square roots and divisions in a row, a third of a stage's time).
template <class Lanes>
inline void addBoundGradient4(const Lanes& b, double r, const double* __restrict u,
                              double* __restrict gu) {
#if defined(__AVX2__) && defined(__FMA__)
  const __m256d sign = _mm256_set1_pd(-0.0);
  const __m256d e = _mm256_sub_pd(_mm256_loadu_pd(u), _mm256_loadu_pd(b.center));
  const __m256d ae = _mm256_andnot_pd(sign, e);
  const __m256d es = _mm256_loadu_pd(b.e_switch);
  const __m256d v2 = _mm256_fnmadd_pd(e, e, _mm256_loadu_pd(b.rho2));  // rho^2 - e^2
  const __m256d v = _mm256_sqrt_pd(_mm256_max_pd(v2, _mm256_setzero_pd()));
  const __m256d inner = _mm256_div_pd(_mm256_mul_pd(_mm256_set1_pd(r), e), v);
  const __m256d mag =
      _mm256_fmadd_pd(_mm256_loadu_pd(b.g2), _mm256_sub_pd(ae, es), _mm256_loadu_pd(b.g1));
  const __m256d outer = _mm256_or_pd(_mm256_andnot_pd(sign, mag), _mm256_and_pd(sign, e));
  const __m256d slope = _mm256_blendv_pd(outer, inner, _mm256_cmp_pd(ae, es, _CMP_LE_OQ));
  _mm256_storeu_pd(gu, _mm256_add_pd(_mm256_loadu_pd(gu), slope));
#else
  for (int i = 0; i < 4; ++i) {
    const double e = u[i] - b.center[i];
    const double ae = std::abs(e);
    const double v = std::sqrt(std::max(b.rho2[i] - e * e, 0.0));
    const double inner = r * e / v;
    const double outer = std::copysign(b.g1[i] + b.g2[i] * (ae - b.e_switch[i]), e);
    gu[i] += ae <= b.e_switch[i] ? inner : outer;
  }
#endif
}

}  // namespace

void InputBoundCost::valueAndSlope(int i, double u, double* value, double* slope) const {
  boundValueAndSlope(bounds_[i], s_.r_slack, u, value, slope);
}

double InputBoundCost::value(double, ConstVecRef, ConstVecRef u) const {
  double total = 0.0;
  for (int i = 0; i < static_cast<int>(bounds_.size()); ++i) {
    double v, g;
    valueAndSlope(i, u[u_offset_ + i], &v, &g);
    total += v;
  }
  return total;
}

void InputBoundCost::addGradientKernel(double, const double*, const double* u, double*,
                                       double* gu) const {
  const int n = static_cast<int>(bounds_.size());
  if (n == 4) {
    static_assert(VelocityDroneModel::kNu == 4, "the four-lane kernel is the drone's");
    addBoundGradient4(lanes_, s_.r_slack, u + u_offset_, gu + u_offset_);
  } else {
    addBoundGradient<0>(bounds_.data(), n, s_.r_slack, u + u_offset_, gu + u_offset_);
  }
}

void InputBoundCost::checkSizes(int, int nu) const {
  requireWithinStage(*this, "u", u_offset_, static_cast<int>(bounds_.size()), nu);
}

bool InputBoundCost::footprint(int* x_begin, int* x_end, int* u_begin, int* u_end) const {
  *x_begin = *x_end = 0;
  *u_begin = u_offset_;
  *u_end = u_offset_ + static_cast<int>(bounds_.size());
  return true;
}

void InputBoundCost::projectInputs(VecRef u) const {
  for (int i = 0; i < static_cast<int>(bounds_.size()); ++i) {
    const double limit = bounds_[i].rho * (1.0 + s_.update_margin);
    double& ui = u[u_offset_ + i];
    ui = std::min(std::max(ui, bounds_[i].center - limit), bounds_[i].center + limit);
  }
}

void InputBoundCost::narrowInputBox(VecRef lo, VecRef hi) const {
  for (int i = 0; i < static_cast<int>(bounds_.size()); ++i) {
    lo[u_offset_ + i] = std::max(lo[u_offset_ + i], bounds_[i].center - bounds_[i].rho);
    hi[u_offset_ + i] = std::min(hi[u_offset_ + i], bounds_[i].center + bounds_[i].rho);
  }
}

double InputBoundCost::multiplier(int i, double u) const {
  const double e = u - bounds_[i].center;
  if (e == 0.0) return s_.r_slack / (2.0 * bounds_[i].rho);
  double v, g;
  valueAndSlope(i, u, &v, &g);
  return g / (2.0 * e);
}

double InputBoundCost::dummy(int i, double u) const {
  return s_.r_slack / (2.0 * multiplier(i, u));
}

// ---------------------------------------------------------------- SigmoidAvoidanceCost (eq. 13)

void SigmoidParams::validate() const {
  const std::pair<const char*, double> fields[] = {{"a", a}, {"b", b}, {"d", d}};
  for (const auto& [key, value] : fields) {
    if (!(std::isfinite(value) && value > 0.0)) {
      throw std::invalid_argument(std::string("SigmoidParams.") + key +
                                  " must be finite and > 0, got " + num(value));
    }
  }
}

double sigmoidCutoffDistance(const SigmoidParams& p, double rel) {
  p.validate();
  if (!(rel > 0.0 && rel < 1.0))
    throw std::invalid_argument("sigmoidCutoffDistance: rel in (0, 1)");
  // Both value/b = sigma and |gradient|/b = 2 r a sigma (1 - sigma) fall monotonically beyond
  // d + 1/sqrt(a); bisect on the larger of the two from there.
  auto worst = [&](double r) {
    double v, dv;
    sigmoidOfSquaredDistance(p, r * r, &v, &dv);
    return std::max(v, 2.0 * r * std::abs(dv)) / p.b;
  };
  double lo = p.d + 1.0 / std::sqrt(p.a), hi = lo;
  while (worst(hi) >= rel) hi *= 2.0;
  for (int k = 0; k < 200 && hi - lo > 1e-9 * hi; ++k) {
    const double mid = 0.5 * (lo + hi);
    (worst(mid) >= rel ? lo : hi) = mid;
  }
  return hi;
}

SigmoidAvoidanceCost::SigmoidAvoidanceCost(int p_offset, int o_offset, const Vec3& o,
                                           const SigmoidParams& params)
    : p_offset_(p_offset), o_offset_(o_offset), o_fixed_(o), params_(params) {
  params_.validate();
  if (p_offset < 0) throw std::invalid_argument("SigmoidAvoidanceCost.p_offset must be >= 0");
  if (o_offset == p_offset) {
    throw std::invalid_argument("SigmoidAvoidanceCost: point and obstacle are the same state");
  }
  if (o_offset < 0 && !o.allFinite()) {
    throw std::invalid_argument("SigmoidAvoidanceCost: fixed obstacle position must be finite");
  }
}

std::shared_ptr<SigmoidAvoidanceCost> SigmoidAvoidanceCost::betweenStates(
    int p_offset, int o_offset, const SigmoidParams& params) {
  if (o_offset < 0) throw std::invalid_argument("SigmoidAvoidanceCost.o_offset must be >= 0");
  return std::make_shared<SigmoidAvoidanceCost>(p_offset, o_offset, Vec3::Zero(), params);
}

std::shared_ptr<SigmoidAvoidanceCost> SigmoidAvoidanceCost::toPoint(int p_offset, const Vec3& o,
                                                                    const SigmoidParams& params) {
  return std::make_shared<SigmoidAvoidanceCost>(p_offset, -1, o, params);
}

void SigmoidAvoidanceCost::checkSizes(int nx, int) const {
  requireWithinStage(*this, "x", p_offset_, 3, nx);
  if (o_offset_ >= 0) requireWithinStage(*this, "x", o_offset_, 3, nx);
}

bool SigmoidAvoidanceCost::footprint(int* x_begin, int* x_end, int* u_begin, int* u_end) const {
  *x_begin = o_offset_ >= 0 ? std::min(p_offset_, o_offset_) : p_offset_;
  *x_end = (o_offset_ >= 0 ? std::max(p_offset_, o_offset_) : p_offset_) + 3;
  *u_begin = *u_end = 0;
  return true;
}

Vec3 SigmoidAvoidanceCost::difference(const double* x) const {
  const Eigen::Map<const Vec3> p(x + p_offset_);
  return o_offset_ >= 0 ? Vec3(p - Eigen::Map<const Vec3>(x + o_offset_)) : Vec3(p - o_fixed_);
}

double SigmoidAvoidanceCost::value(double, ConstVecRef x, ConstVecRef) const {
  double v, dv;
  sigmoidOfSquaredDistance(params_, difference(x.data()).squaredNorm(), &v, &dv);
  return v;
}

void SigmoidAvoidanceCost::addGradientKernel(double, const double* x, const double*, double* gx,
                                             double*) const {
  const Vec3 diff = difference(x);
  double v, dv;
  sigmoidOfSquaredDistance(params_, diff.squaredNorm(), &v, &dv);
  const Vec3 gp = 2.0 * dv * diff;  // d|p - o|^2 / dp = 2 (p - o)
  Eigen::Map<Vec3>(gx + p_offset_) += gp;
  if (o_offset_ >= 0) Eigen::Map<Vec3>(gx + o_offset_) -= gp;
}

// ---------------------------------------------------------------- BoxWallCost

BoxWallCost::BoxWallCost(int p_offset, const Vec3& lo, const Vec3& hi, double weight, double knee)
    : p_offset_(p_offset), lo_(lo), hi_(hi), w_(weight), k_(knee) {
  if (p_offset < 0) throw std::invalid_argument("BoxWallCost.p_offset must be >= 0");
  for (int a = 0; a < 3; ++a) {
    if (!(std::isfinite(lo[a]) && std::isfinite(hi[a]) && lo[a] <= hi[a])) {
      throw std::invalid_argument("BoxWallCost: axis " + std::to_string(a) +
                                  " must be finite with lo <= hi, got [" + num(lo[a]) + ", " +
                                  num(hi[a]) + "]");
    }
  }
  if (!(std::isfinite(weight) && weight > 0.0)) {
    throw std::invalid_argument("BoxWallCost.weight must be finite and > 0, got " + num(weight));
  }
  if (!(std::isfinite(knee) && knee > 0.0)) {
    throw std::invalid_argument("BoxWallCost.knee must be finite and > 0, got " + num(knee));
  }
  w_over_k_ = w_ / k_;
}

void BoxWallCost::checkSizes(int nx, int) const {
  requireWithinStage(*this, "x", p_offset_, 3, nx);
}

bool BoxWallCost::footprint(int* x_begin, int* x_end, int* u_begin, int* u_end) const {
  *x_begin = p_offset_;
  *x_end = p_offset_ + 3;
  *u_begin = *u_end = 0;
  return true;
}

double BoxWallCost::value(double, ConstVecRef x, ConstVecRef) const {
  double total = 0.0;
  for (int a = 0; a < 3; ++a) {
    const double p = x[p_offset_ + a];
    const double v = std::max(lo_[a] - p, p - hi_[a]);
    if (!(v > 0.0)) continue;
    total += v < k_ ? w_over_k_ * v * v * v / 3.0 : w_ * (v * v - k_ * v + k_ * k_ / 3.0);
  }
  return total;
}

void BoxWallCost::addGradientKernel(double, const double* x, const double*, double* gx,
                                    double*) const {
  const double* p = x + p_offset_;
  double* g = gx + p_offset_;
  for (int a = 0; a < 3; ++a) {
    const double below = lo_[a] - p[a], above = p[a] - hi_[a];
    if (below > 0.0) {
      g[a] -= below < k_ ? w_over_k_ * below * below : w_ * (2.0 * below - k_);
    } else if (above > 0.0) {
      g[a] += above < k_ ? w_over_k_ * above * above : w_ * (2.0 * above - k_);
    }
  }
}

}  // namespace fleetmpc
