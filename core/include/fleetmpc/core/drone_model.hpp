#pragma once
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "fleetmpc/core/dynamics.hpp"

namespace fleetmpc {

/// Named model parameters (name -> value), as a scenario's `drones[].model` gives them.
using ModelParameters = std::map<std::string, double>;

/// One parameter of a drone model type: its default and range, so that a loader validates and
/// documents any registered model without knowing it (docs/library.md).
struct ModelParameter {
  std::string name;
  double default_value = 0.0;
  double min = 0.0, max = 0.0;  ///< the range [min, max], or (min, max] with min_open
  bool min_open = false;
  std::string unit;     ///< as in the range's message: "1/s", "per unit command", "s"
  std::string meaning;  ///< one line, for the reference
};

/// A drone's prediction model: a DynamicsModel whose first six states are the measured ones,
/// [x_W, y_W, z_W, psi, vx_V, vy_V] (what DroneState carries: world position, yaw, body-frame
/// velocities), and whose four inputs are the velocity command [u_f, u_s, u_z, u_psi] (what
/// VelocityCommand carries). States beyond the sixth are internal (a lag's rate, an actuator):
/// the model estimates them from the measurement, its previous estimate and the command applied
/// since (estimate(), an observer without state of its own: the caller keeps the estimate).
/// Like every DynamicsModel it holds parameters only (docs/library.md, model and data).
class DroneModel : public DynamicsModel {
 public:
  static constexpr int kMeasured = 6;    ///< the measured states, first in the model's state
  static constexpr int kCommand = 4;     ///< the inputs: the velocity command
  static constexpr int kMaxStates = 16;  ///< nx bound (fixed-size scratch of the fleet's checks)
  enum Measured { kX = 0, kY, kZ, kPsi, kVx, kVy };
  enum Command { kUf = 0, kUs, kUz, kUpsi };

  int nu() const final { return kCommand; }
  int positionIndex() const final { return kX; }
  int yawIndex() const final { return kPsi; }
  /// The registry's name of the model's type ("velocity", "velocity_lag").
  virtual std::string type() const = 0;
  /// Every parameter of the type with its value.
  virtual ModelParameters parameters() const = 0;
  /// The drone's own hover as an input of this model at state x (nx entries): the body-frame
  /// velocities decay with time constant tau, altitude and yaw are held, each input in [-1, 1].
  virtual Vec4 hoverInput(ConstVecRef x, double time_constant) const = 0;
  /// The state (nx entries) at a first measurement, the internal states at rest. Default: the
  /// measurement and zeros.
  virtual void initialEstimate(const Vec6& measured, VecRef estimate) const;
  /// The state (nx entries) after `dt` seconds of `command`, from the previous estimate and the
  /// new measurement; `previous` and `estimate` may be the same vector. Default (nx = 6 and any
  /// model whose internal states need no observer): the measurement, internal states kept.
  virtual void estimate(const Vec6& measured, ConstVecRef previous, const Vec4& command, double dt,
                        VecRef estimate) const;
  /// Explicit Euler from x (nx doubles, in place) with step h: `held` steps of the command u,
  /// then `hover` steps of the drone's own hover (hoverInput with time constant tau, at each
  /// step's state): what a drone does when commands stop (the fleet's braking check, every
  /// update for every drone). `data`: x's data (dataSize() doubles, as fKernel(x) leaves it),
  /// kept current for the next call on the same path; or null. Default: fKernel and hoverInput
  /// per step; a model may override it with its kernels inlined.
  virtual void eulerSteps(double* x, double* data, const Vec4& u, int held, double tau, int hover,
                          double h) const;
};

using DroneModelPtr = std::shared_ptr<const DroneModel>;

/// Drone model types by name: a type's parameters (defaults, ranges) and its constructor. The
/// scenario loader validates and documents `drones[].model` from here and the fleet builds its
/// models here, so a new model is one DroneModel class and one registration line (the
/// built-ins: registerBuiltinDroneModels in core/src/drone_model.cpp; an application calls add()).
class DroneModelRegistry {
 public:
  /// Builds a model from complete, validated parameters (every parameter of the type present).
  using Factory = std::function<DroneModelPtr(const ModelParameters&)>;
  struct Entry {
    std::string type;
    std::string description;  ///< one line, for the reference
    std::vector<ModelParameter> parameters;
    Factory make;
  };

  /// The process-wide registry, with the built-in models.
  static DroneModelRegistry& instance();
  /// Registers a type; throws std::invalid_argument on an empty or duplicate name, a default
  /// outside its range or a missing factory.
  void add(Entry entry);
  /// The type's entry, or null.
  const Entry* find(const std::string& type) const;
  std::vector<std::string> types() const;
  /// `given` with the defaults of the parameters it lacks. Throws std::invalid_argument naming
  /// the type and the parameter for an unknown type or parameter and a value out of range.
  ModelParameters complete(const std::string& type, const ModelParameters& given) const;
  /// complete(), then the type's factory; throws as complete() does, and std::invalid_argument
  /// if the model it builds is not of the type's shape (nx in [6, kMaxStates]).
  DroneModelPtr create(const std::string& type, const ModelParameters& given = {}) const;

 private:
  std::vector<Entry> entries_;
};

/// `value` of parameter `p` of model type `type` checked against its range: std::invalid_argument
/// "drone model 'velocity': b_f must be in (0, 50] per unit command, got 0" otherwise.
void checkModelParameter(const std::string& type, const ModelParameter& p, double value);

}  // namespace fleetmpc
