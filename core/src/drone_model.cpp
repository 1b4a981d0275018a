#include "fleetmpc/core/drone_model.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "fleetmpc/core/velocity_drone_model.hpp"
#include "fleetmpc/core/velocity_lag_drone_model.hpp"

namespace fleetmpc {
namespace {

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

// The built-in drone models: one line per model type.
void registerBuiltinDroneModels(DroneModelRegistry& r) {
  r.add(VelocityDroneModel::registryEntry());
  r.add(VelocityLagDroneModel::registryEntry());
}

}  // namespace

void DroneModel::initialEstimate(const Vec6& measured, VecRef estimate) const {
  estimate.setZero();
  estimate.head<kMeasured>() = measured;
}

void DroneModel::estimate(const Vec6& measured, ConstVecRef /*previous*/, const Vec4& /*command*/,
                          double /*dt*/, VecRef estimate) const {
  estimate.head<kMeasured>() = measured;
}

void DroneModel::eulerSteps(double* x, double* data, const Vec4& u, int held, double tau, int hover,
                            double h) const {
  const int n = nx();
  double dx[kMaxStates];
  for (int k = 0; k < held + hover; ++k) {
    const Vec4 uk = k < held ? u : hoverInput(Eigen::Map<const Vec>(x, n), tau);
    fKernel(x, uk.data(), dx, nullptr);
    for (int i = 0; i < n; ++i) x[i] += h * dx[i];
  }
  if (data) fKernel(x, u.data(), dx, data);  // x's data for the next call
}

void checkModelParameter(const std::string& type, const ModelParameter& p, double value) {
  const bool below = p.min_open ? !(value > p.min) : !(value >= p.min);
  if (!std::isfinite(value) || below || !(value <= p.max)) {
    throw std::invalid_argument("drone model '" + type + "': " + p.name + " must be in " +
                                (p.min_open ? "(" : "[") + num(p.min) + ", " + num(p.max) + "] " +
                                p.unit + ", got " + num(value));
  }
}

DroneModelRegistry& DroneModelRegistry::instance() {
  static DroneModelRegistry* registry = [] {
    auto* r = new DroneModelRegistry;  // never destroyed: models may be made at exit
    registerBuiltinDroneModels(*r);
    return r;
  }();
  return *registry;
}

void DroneModelRegistry::add(Entry entry) {
  if (entry.type.empty()) throw std::invalid_argument("DroneModelRegistry::add: empty type name");
  if (find(entry.type)) {
    throw std::invalid_argument("DroneModelRegistry::add: drone model type '" + entry.type +
                                "' is already registered");
  }
  if (!entry.make) {
    throw std::invalid_argument("DroneModelRegistry::add: drone model type '" + entry.type +
                                "' has no factory");
  }
  for (const ModelParameter& p : entry.parameters) {
    if (p.name.empty() || p.name == "type") {
      throw std::invalid_argument("DroneModelRegistry::add: drone model type '" + entry.type +
                                  "': parameter name '" + p.name + "' is not allowed");
    }
    checkModelParameter(entry.type, p, p.default_value);
  }
  entries_.push_back(std::move(entry));
}

const DroneModelRegistry::Entry* DroneModelRegistry::find(const std::string& type) const {
  for (const Entry& e : entries_) {
    if (e.type == type) return &e;
  }
  return nullptr;
}

std::vector<std::string> DroneModelRegistry::types() const {
  std::vector<std::string> names;
  for (const Entry& e : entries_) names.push_back(e.type);
  return names;
}

ModelParameters DroneModelRegistry::complete(const std::string& type,
                                             const ModelParameters& given) const {
  const Entry* e = find(type);
  if (!e) {
    throw std::invalid_argument("unknown drone model type '" + type +
                                "' (registered: " + joined(types()) + ")");
  }
  std::vector<std::string> names;
  for (const ModelParameter& p : e->parameters) names.push_back(p.name);
  for (const auto& [name, value] : given) {
    (void)value;
    bool known = false;
    for (const std::string& n : names) known = known || n == name;
    if (!known) {
      throw std::invalid_argument("drone model '" + type + "': unknown parameter '" + name +
                                  "' (parameters: " + joined(names) + ")");
    }
  }
  ModelParameters out;
  for (const ModelParameter& p : e->parameters) {
    const auto it = given.find(p.name);
    const double v = it == given.end() ? p.default_value : it->second;
    checkModelParameter(type, p, v);
    out[p.name] = v;
  }
  return out;
}

DroneModelPtr DroneModelRegistry::create(const std::string& type,
                                         const ModelParameters& given) const {
  const ModelParameters params = complete(type, given);
  DroneModelPtr m = find(type)->make(params);
  if (!m || m->nx() < DroneModel::kMeasured || m->nx() > DroneModel::kMaxStates) {
    throw std::invalid_argument(
        "drone model '" + type + "': its factory built " +
        (m ? "a model of " + std::to_string(m->nx()) + " states" : std::string("nothing")) +
        " (a drone model has 6 to " + std::to_string(DroneModel::kMaxStates) + " states)");
  }
  return m;
}

}  // namespace fleetmpc
