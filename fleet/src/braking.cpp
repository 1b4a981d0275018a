#include "fleetmpc/fleet/braking.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace fleetmpc {
namespace {

constexpr double kMinStep = 0.02;   // [s] path sample step
constexpr double kSubstep = 0.005;  // [s] integration step inside a sample
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPredictionMargin = 0.05;  // [m] added to min_separation

// Closest approach of two points moving linearly over one sample step: d(s) = d0 + s (d1 - d0),
// s in [0, 1].
double segmentMin(const Vec3& d0, const Vec3& d1) {
  const Vec3 e = d1 - d0;
  const double ee = e.squaredNorm();
  const double s = ee > 0.0 ? std::min(1.0, std::max(0.0, -d0.dot(e) / ee)) : 0.0;
  return (d0 + s * e).norm();
}

bool boxesApart(const Vec3& lo_a, const Vec3& hi_a, const Vec3& lo_b, const Vec3& hi_b,
                double gap) {
  for (int k = 0; k < 3; ++k) {
    if (lo_a[k] - hi_b[k] > gap || lo_b[k] - hi_a[k] > gap) return true;
  }
  return false;
}

void bounds(const Vec3* p, int n, Vec3* lo, Vec3* hi) {
  *lo = p[0];
  *hi = p[0];
  for (int k = 1; k < n; ++k) {
    *lo = lo->cwiseMin(p[k]);
    *hi = hi->cwiseMax(p[k]);
  }
}

}  // namespace

void FailsafeSettings::validate() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("FailsafeSettings." + what);
  };
  if (!(hover_time_constant > 0.0 && hover_time_constant <= 10.0)) {
    fail("hover_time_constant must be in (0, 10] s, got " + std::to_string(hover_time_constant));
  }
  if (!(command_hold >= 0.0 && command_hold <= 5.0)) {
    fail("command_hold must be in [0, 5] s, got " + std::to_string(command_hold));
  }
  if (!std::isfinite(min_separation)) fail("min_separation must be finite");
}

Vec4 hoverInput(const VelocityDroneParams& p, const Vec6& x, double tau) {
  return VelocityDroneModel::hoverInputFor(p, x.data(), tau);
}

Vec4 hoverInput(const DroneModel& m, const Vec6& measured, double tau) {
  std::array<double, DroneModel::kMaxStates> buf;
  Eigen::Map<Vec> x(buf.data(), m.nx());
  m.initialEstimate(measured, x);
  return m.hoverInput(x, tau);
}

BrakingPredictor::BrakingPredictor(const FailsafeSettings& s) : s_(s) {
  s_.validate();
}

double BrakingPredictor::sampleStep(double hold) const {
  return std::max(kMinStep, horizon(hold) / (kMaxSamples - 1));
}

int BrakingPredictor::path(const DroneModel& m, const Vec6& x0, const Vec4& u_held, double hold,
                           double step, Vec3* out) const {
  const double end = horizon(hold);
  const int substeps = std::max(1, static_cast<int>(std::ceil(step / kSubstep - 1e-9)));
  const double h = step / substeps;
  // The model's full state from the measurement (internal states at rest), in fixed scratch:
  // the check runs every update for every drone and allocates nothing.
  std::array<double, DroneModel::kMaxStates> xb, dxb, data;
  Eigen::Map<Vec> x(xb.data(), m.nx());
  m.initialEstimate(x0, x);
  double* d = m.dataSize() <= DroneModel::kMaxStates ? data.data() : nullptr;
  if (d) m.fKernel(xb.data(), u_held.data(), dxb.data(), d);  // x's data (the yaw's trig)
  int n = 0;
  out[n++] = x.head<3>();
  double t = 0.0;
  while (n < kMaxSamples && t < end - 1e-12) {
    // Explicit Euler at 5 ms (DroneModel::eulerSteps): the path is a prediction for a distance
    // check, not a trajectory to follow (its error is far below the check's margin). The
    // command until `hold`, the drone's hover after.
    int held = 0;
    for (int k = 0; k < substeps; ++k, t += h) held += t < hold;
    m.eulerSteps(xb.data(), d, u_held, held, s_.hover_time_constant, substeps - held, h);
    out[n++] = x.head<3>();
  }
  return n;
}

void SilentDroneEnvelope::compute(const BrakingPredictor& b, const DroneModel& p,
                                  const Vec6& last_state, const Vec4& last_command, double hold) {
  const double step = b.sampleStep(hold);
  const int n_held = b.path(p, last_state, last_command, hold, step, points.data());
  const Vec4 hover = hoverInput(p, last_state, b.settings().hover_time_constant);
  const int n_now = b.path(p, last_state, hover, 0.0, step, points.data() + n_held);
  n = n_held + n_now;
  bounds(points.data(), n, &lo, &hi);
  // Chain points along the held path by arc length (start, 1/3, 2/3, stop), and where the hover
  // at once stops.
  double length = 0.0;
  for (int k = 1; k < n_held; ++k) length += (points[k] - points[k - 1]).norm();
  chain[0] = points[0];
  int next = 1;
  double walked = 0.0;
  for (int k = 1; k < n_held && next < 3; ++k) {
    walked += (points[k] - points[k - 1]).norm();
    while (next < 3 && walked >= length * next / 3.0) chain[next++] = points[k];
  }
  while (next < 3) chain[next++] = points[n_held - 1];
  chain[3] = points[n_held - 1];
  chain[4] = points[n - 1];
}

double SilentDroneEnvelope::distance(const Vec3& q) const {
  double d2 = kInf;
  for (int k = 0; k < n; ++k) d2 = std::min(d2, (points[k] - q).squaredNorm());
  return std::sqrt(d2);
}

BrakingSafetyCheck::BrakingSafetyCheck(const FailsafeSettings& s) : s_(s), predictor_(s) {
  if (s_.min_separation < 0.0) {
    throw std::invalid_argument(
        "BrakingSafetyCheck: min_separation unset (Scenario::validate sets it from the pair d)");
  }
  step_ = predictor_.sampleStep(s_.command_hold);
}

void BrakingSafetyCheck::reserve(int drones) {
  const auto m = static_cast<std::size_t>(std::max(drones, 0));
  if (paths_.size() >= m) return;
  paths_.resize(m);
  counts_.resize(m);
  lo_.resize(m);
  hi_.resize(m);
}

void BrakingSafetyCheck::predict(int i, const DroneModel& p, const Vec6& x, const Vec4& u,
                                 double hold) {
  counts_[i] = predictor_.path(p, x, u, hold, step_, paths_[i].data());
  bounds(paths_[i].data(), counts_[i], &lo_[i], &hi_[i]);
}

double pathsClearance(const Vec3* a, int na, const Vec3* b, int nb) {
  const int n = std::max(na, nb);
  auto at = [](const Vec3* p, int count, int k) -> const Vec3& {
    return p[std::min(k, count - 1)];
  };
  double best = (at(a, na, 0) - at(b, nb, 0)).norm();
  for (int k = 1; k < n; ++k) {
    best = std::min(best,
                    segmentMin(at(a, na, k - 1) - at(b, nb, k - 1), at(a, na, k) - at(b, nb, k)));
  }
  return best;
}

// Same time base: both drones lose the manager at once.
double BrakingSafetyCheck::pathClearance(int i, int j) const {
  return pathsClearance(paths_[i].data(), counts_[i], paths_[j].data(), counts_[j]);
}

double BrakingSafetyCheck::silentClearance(int i, const SilentDroneEnvelope& e) const {
  // Not on a time base: where in its envelope the silent drone is, is unknown.
  double best = kInf;
  for (int k = 0; k < counts_[i]; ++k) best = std::min(best, e.distance(paths_[i][k]));
  return best;
}

int BrakingSafetyCheck::apply(const std::vector<const DroneModel*>& models,
                              const std::vector<Vec6>& states, std::vector<Vec4>* commands,
                              std::vector<char>* brake, const SilentDroneEnvelope* const* silent,
                              int n_silent) {
  const int m = static_cast<int>(states.size());
  if (static_cast<int>(models.size()) != m || static_cast<int>(commands->size()) != m) {
    throw std::invalid_argument("BrakingSafetyCheck::apply: " + std::to_string(models.size()) +
                                " models and " + std::to_string(commands->size()) +
                                " commands for " + std::to_string(m) + " drones");
  }
  reserve(m);
  brake->assign(static_cast<std::size_t>(m), 0);  // within capacity after the first call
  min_clearance_ = kInf;
  if (!s_.braking_check) return 0;
  for (int i = 0; i < m; ++i) predict(i, *models[i], states[i], (*commands)[i], s_.command_hold);
  // The prediction is within 2 cm of the plant over a braking (test); the sampled time base can
  // miss a closest approach between samples by less than the segment's: 5 cm of margin.
  const double gap = s_.min_separation + kPredictionMargin;
  int braked = 0;
  // Each pass brakes the drones of every conflict found; braking only shortens a path, but a
  // shorter path can meet another one at a different time, so pass again until nothing changes.
  for (int pass = 0; pass <= m; ++pass) {
    bool changed = false;
    auto brakeDrone = [&](int i) {
      if ((*brake)[i]) return;
      (*brake)[i] = 1;
      ++braked;
      changed = true;
      (*commands)[i] = hoverInput(*models[i], states[i], s_.hover_time_constant);
      predict(i, *models[i], states[i], (*commands)[i], 0.0);
    };
    for (int i = 0; i < m; ++i) {
      for (int s = 0; s < n_silent; ++s) {
        if (boxesApart(lo_[i], hi_[i], silent[s]->lo, silent[s]->hi, gap)) continue;
        if (silentClearance(i, *silent[s]) < gap) brakeDrone(i);
      }
      for (int j = i + 1; j < m; ++j) {
        if (boxesApart(lo_[i], hi_[i], lo_[j], hi_[j], gap)) continue;
        if (pathClearance(i, j) < gap) {
          brakeDrone(i);
          brakeDrone(j);
        }
      }
    }
    if (!changed) break;
  }
  for (int i = 0; i < m; ++i) {
    for (int s = 0; s < n_silent; ++s) {
      if (!boxesApart(lo_[i], hi_[i], silent[s]->lo, silent[s]->hi, gap)) {
        min_clearance_ = std::min(min_clearance_, silentClearance(i, *silent[s]));
      }
    }
    for (int j = i + 1; j < m; ++j) {
      if (!boxesApart(lo_[i], hi_[i], lo_[j], hi_[j], gap))
        min_clearance_ = std::min(min_clearance_, pathClearance(i, j));
    }
  }
  return braked;
}

}  // namespace fleetmpc
