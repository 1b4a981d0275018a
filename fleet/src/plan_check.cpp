#include "fleetmpc/fleet/plan_check.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace fleetmpc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kEulerStep = 0.005;  // [s] as BrakingPredictor's integration (the pairs' reach)
// [s] the braking walk's Euler steps: over one held period (0.1 s) a 25 ms step is within a
// millimetre of the 5 ms one; the hover's free decay sums to v tau at any step.
constexpr double kHeldStep = 0.025;
constexpr double kHoverStep = 0.02;
// The hover's remaining travel from speed v is v tau while it does not saturate (v' = -v / tau);
// a saturated hover decelerates less at first: the bound allows half as much again.
constexpr double kTailFactor = 1.5;
// Over one period (0.1 s) the held command's path is nearly straight: its farthest point from the
// start is bounded by the chord with this allowance (the pairs' reach, a filter only).
constexpr double kChordFactor = 1.25;

// The model's state from the measurement and its data (the yaw's trig), as BrakingPredictor.
struct ModelState {
  std::array<double, DroneModel::kMaxStates> x, dx, data;
  double* d = nullptr;
  ModelState(const DroneModel& m, const Vec6& measured, const Vec4& u) {
    Eigen::Map<Vec> xm(x.data(), m.nx());
    m.initialEstimate(measured, xm);
    d = m.dataSize() <= DroneModel::kMaxStates ? data.data() : nullptr;
    if (d) m.fKernel(x.data(), u.data(), dx.data(), d);
  }
  Vec3 position() const { return Vec3(x[0], x[1], x[2]); }
};

int heldSteps(double hold) {
  return static_cast<int>(std::lround(hold / kEulerStep));
}

}  // namespace

const char* toString(PlanFault f) {
  switch (f) {
    case PlanFault::kNone:
      return "none";
    case PlanFault::kNotOk:
      return "update not ok";
    case PlanFault::kMapStage:
      return "predicted point";
    case PlanFault::kMapSegment:
      return "between predicted points";
    case PlanFault::kMapBraking:
      return "braking path";
    case PlanFault::kPairStage:
      return "predictions";
    case PlanFault::kPairBraking:
      return "braking paths";
  }
  return "?";
}

PlanChecker::PlanChecker(const PlanCheckSettings& s, const StaticClearance& map)
    : s_(s), map_(map), predictor_(s.failsafe) {
  if (!(s_.period > 0.0 && s_.period <= 5.0)) {
    throw std::invalid_argument("PlanChecker: period must be in (0, 5] s, got " +
                                std::to_string(s_.period));
  }
  if (s_.map_below > 0.0 && !map_.distance) {
    throw std::invalid_argument("PlanChecker: a map part (map_below > 0) needs a clearance");
  }
  step_ = predictor_.sampleStep(s_.period);
}

void PlanChecker::reserve(int drones) {
  const auto m = static_cast<std::size_t>(std::max(drones, 0));
  if (verdicts_.capacity() < m) verdicts_.reserve(m);
  if (paths_.size() < m) {
    paths_.resize(m);
    counts_.resize(m);
    reach_.resize(m);
  }
}

bool PlanChecker::segmentClear(const Vec3& a, double da, const Vec3& b, double db, double below,
                               double* worst, Vec3* at) const {
  const double len = (b - a).norm();
  // Every point of the segment is within s of a and len - s of b: the field there is at least
  // max(da - L s, db - L (len - s)) >= (da + db - L len) / 2.
  const double L = map_.lipschitz;
  if (da + db - L * len >= 2.0 * below) return true;
  // Samples, each clearing its neighbourhood by the slope bound where it can (sphere tracing);
  // at least 1/64 of the segment per step.
  double s = 0.0, d = da;
  const double min_step = len / 64.0;
  while (s < len) {
    s = std::min(len, s + std::max(min_step, (d - below) / L));
    const Vec3 q = a + (s / len) * (b - a);
    d = field(q);
    if (d < below) {
      *worst = d;
      *at = q;
      return false;
    }
  }
  return true;
}

double PlanChecker::walkBraking(const DroneModel& m, const Vec6& x0, const Vec4& u, double hold,
                                double below, double* t_at, Vec3* at) const {
  const double tau = s_.failsafe.hover_time_constant;
  ModelState st(m, x0, u);
  const Vec3 p0 = st.position();
  const double d0 = field(p0);
  *t_at = 0.0;
  *at = p0;
  if (d0 < below) return d0;
  // The held period in steps of at most kHeldStep: the first alone for the speed at the start.
  // Under a constant command the path bends from its chord by at most |dv| T / 8 (the sagitta of
  // a constant acceleration); the chord is checked that much further out.
  const int held = std::max(1, static_cast<int>(std::ceil(hold / kHeldStep - 1e-9)));
  const double hh = hold / held;
  ModelState run = st;
  m.eulerSteps(run.x.data(), run.d, u, 1, tau, 0, hh);
  const Vec3 v0 = (run.position() - p0) / hh;
  if (held > 1) m.eulerSteps(run.x.data(), run.d, u, held - 1, tau, 0, hh);
  const Vec3 p1 = run.position();
  const double sag = 0.125 * ((p1 - p0) / hold - v0).norm() * 2.0 * hold;
  const double d1 = field(p1);
  double worst = 0.0;
  Vec3 w = Vec3::Zero();
  if (d1 < below || !segmentClear(p0, d0, p1, d1, below + sag, &worst, &w)) {
    *t_at = d1 < below ? hold : 0.5 * hold;
    *at = d1 < below ? p1 : w;
    return d1 < below ? d1 : worst - sag;
  }
  double best = std::min(d0, d1);
  // The hover in steps of h, the field where the slope bound from the last evaluated point no
  // longer clears the path (a step's points lie within its chord of its end). Once it decays
  // freely (each step the velocity times r = 1 - h / tau, the direction kept: the velocity model
  // with its inputs inside the box), the rest is a straight line, the geometric sum of the steps
  // to come, v tau long whatever h: one segment. Else done when the rest of the hover (at most
  // kTailFactor v tau) cannot reach `below`.
  const double h = std::min(kHoverStep, 0.2 * tau);
  const double L = map_.lipschitz;
  const double end = predictor_.horizon(hold);
  const double r = 1.0 - h / tau;
  Vec3 pe = p1, prev = p1, step_prev = Vec3::Zero();
  double de = d1;
  bool first = true;
  for (double t = hold; t < end - 1e-12; t += h) {
    m.eulerSteps(run.x.data(), run.d, u, 0, tau, 1, h);
    const Vec3 p = run.position();
    const Vec3 step = p - prev;
    if (L * ((p - pe).norm() + step.norm()) > de - below) {
      pe = p;
      de = field(p);
      if (de < best) {
        best = de;
        *t_at = t + h;
        *at = p;
      }
      if (de < below) return de;
    }
    if (!first && (step - r * step_prev).norm() <= 1e-3 * step_prev.norm() + 1e-12) {
      const Vec3 stop = p + step * (r / (1.0 - r));
      const double dp = (p - pe).squaredNorm() == 0.0 ? de : field(p);
      const double ds = field(stop);
      if (ds < below || !segmentClear(p, dp, stop, ds, below, &worst, &w)) {
        *t_at = t + h + (ds < below ? 4.0 * tau : tau);
        *at = ds < below ? stop : w;
        return ds < below ? ds : worst;
      }
      return std::min(best, std::min(dp, ds));
    }
    const double v = step.norm() / (h);
    if (L * ((p - pe).norm() + kTailFactor * v * tau) <= de - below) break;
    prev = p;
    step_prev = step;
    first = false;
  }
  return best;
}

void PlanChecker::predictPair(int i, const DroneModel& m, const Vec6& x, const Vec4& u,
                              bool braking) {
  if (braking) {
    const Vec4 hover = hoverInput(m, x, s_.failsafe.hover_time_constant);
    counts_[i] = predictor_.path(m, x, hover, 0.0, step_, paths_[i].data());
  } else {
    counts_[i] = predictor_.path(m, x, u, s_.period, step_, paths_[i].data());
  }
}

double PlanChecker::pathClearance(int i, int j) const {
  return pathsClearance(paths_[i].data(), counts_[i], paths_[j].data(), counts_[j]);
}

int PlanChecker::check(const FleetController& c, const std::vector<Vec6>& states,
                       const std::vector<Vec4>& commands, bool ok, std::vector<char>* unsafe) {
  const int n = c.droneCount();
  reserve(n);
  verdicts_.assign(static_cast<std::size_t>(n), PlanVerdict{});
  unsafe->assign(static_cast<std::size_t>(n), 0);
  map_clearance_ = pair_clearance_ = kInf;
  const double tau = s_.failsafe.hover_time_constant;
  for (int i = 0; i < n; ++i) {
    PlanVerdict& v = verdicts_[i];
    if (!ok) {
      v.fault = PlanFault::kNotOk;
      (*unsafe)[i] = 1;
      continue;
    }
    if (s_.map_below <= 0.0) continue;
    const double d_now = field(states[i].head<3>());
    // Pushed inside already: no deeper than it is, so that it may fly out.
    const double below = std::min(s_.map_below, d_now);
    // Predicted points and the segments between them (stage 1 on; the first period is the
    // braking path's).
    Vec3 prev = c.predictedPosition(i, 1);
    double d_prev = field(prev);
    if (d_prev < below) v = {PlanFault::kMapStage, 1, 0.0, d_prev, prev, -1};
    // The slope bound from the last point clears the next one and the segment to it without a
    // query while it can (d_prev is then a lower bound, which segmentClear accepts).
    const double L = map_.lipschitz;
    for (int k = 2; k <= s_.stages && v.fault == PlanFault::kNone; ++k) {
      const Vec3 q = c.predictedPosition(i, k);
      double d = d_prev - L * (q - prev).norm();
      if (d < below) {
        d = field(q);
        if (d < below) {
          v = {PlanFault::kMapStage, k, 0.0, d, q, -1};
          break;
        }
        double worst = 0.0;
        Vec3 at = Vec3::Zero();
        if (!segmentClear(prev, d_prev, q, d, below, &worst, &at)) {
          v = {PlanFault::kMapSegment, k - 1, 0.0, worst, at, -1};
          break;
        }
      }
      prev = q;
      d_prev = d;
    }
    if (v.fault == PlanFault::kNone) {
      double t_at = 0.0;
      Vec3 at = Vec3::Zero();
      const double d =
          walkBraking(c.droneModel(i), states[i], commands[i], s_.period, below, &t_at, &at);
      if (d < below) {
        v = {PlanFault::kMapBraking, 0, t_at, d, at, -1};
      } else {
        map_clearance_ = std::min(map_clearance_, d);
      }
    }
    if (v.fault != PlanFault::kNone) (*unsafe)[i] = 1;
  }
  if (s_.pair_below <= 0.0 || n < 2)
    return static_cast<int>(std::count(unsafe->begin(), unsafe->end(), 1));
  // Pair part: the predictions at the same stage (checkPairPlans' rule).
  const double below2 = s_.pair_below * s_.pair_below;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const double now = (states[i].head<3>() - states[j].head<3>()).norm();
      const double b2 = std::min(below2, now * now);
      for (int k = 1; k <= s_.stages; ++k) {
        const double d2 = (c.predictedPosition(i, k) - c.predictedPosition(j, k)).squaredNorm();
        if (d2 >= b2) continue;
        const double d = std::sqrt(d2);
        if (verdicts_[i].fault == PlanFault::kNone)
          verdicts_[i] = {PlanFault::kPairStage, k, 0.0, d, c.predictedPosition(i, k), j};
        if (verdicts_[j].fault == PlanFault::kNone)
          verdicts_[j] = {PlanFault::kPairStage, k, 0.0, d, c.predictedPosition(j, k), i};
        (*unsafe)[i] = (*unsafe)[j] = 1;
        break;
      }
    }
  }
  // Braking paths of the drones that can meet: how far each path can reach (the held period's
  // chord and the hover's tail, as walkBraking's bound), and only pairs nearer than both reaches
  // and the bound are predicted.
  for (int i = 0; i < n; ++i) {
    ModelState st(c.droneModel(i), states[i], commands[i]);
    const Vec3 p0 = st.position();
    c.droneModel(i).eulerSteps(st.x.data(), st.d, commands[i], heldSteps(s_.period), tau, 0,
                               kEulerStep);
    const Vec3 p1 = st.position();
    c.droneModel(i).eulerSteps(st.x.data(), st.d, commands[i], 0, tau, 1, kEulerStep);
    const double v1 = (st.position() - p1).norm() / kEulerStep;
    reach_[i] = kChordFactor * (p1 - p0).norm() + kTailFactor * v1 * tau;
    counts_[i] = 0;  // predicted when needed
  }
  auto predicted = [&](int i) {
    if (counts_[i] == 0) predictPair(i, c.droneModel(i), states[i], commands[i], (*unsafe)[i]);
  };
  for (int pass = 0; pass <= n; ++pass) {
    bool changed = false;
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        if ((*unsafe)[i] && (*unsafe)[j]) continue;  // both on paths found clear before
        const double now = (states[i].head<3>() - states[j].head<3>()).norm();
        if (now - reach_[i] - reach_[j] >= s_.pair_below) continue;
        predicted(i);
        predicted(j);
        const double d = pathClearance(i, j);
        if (d >= std::min(s_.pair_below, now)) continue;
        for (int a : {i, j}) {
          if ((*unsafe)[a]) continue;
          (*unsafe)[a] = 1;
          changed = true;
          const int o = a == i ? j : i;
          verdicts_[a] = {PlanFault::kPairBraking, 0, 0.0, d, states[a].head<3>(), o};
          predictPair(a, c.droneModel(a), states[a], commands[a], true);
        }
      }
    }
    if (!changed) break;
  }
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (counts_[i] > 0 && counts_[j] > 0)
        pair_clearance_ = std::min(pair_clearance_, pathClearance(i, j));
    }
  }
  return static_cast<int>(std::count(unsafe->begin(), unsafe->end(), 1));
}

}  // namespace fleetmpc
