#pragma once
// Test hooks of FleetController (fault injection): the planned inputs of its solver, between
// updates. Not part of the installed API, as SolverTestAccess is not.
#include "fleetmpc/core/solver_test_access.hpp"
#include "fleetmpc/fleet/controller.hpp"

namespace fleetmpc {

struct FleetControllerTestAccess {
  /// The solver's planned inputs U (stage i at i * nu): a write changes the next warm start.
  static Vec& plannedInputs(FleetController& c) { return SolverTestAccess::inputs(*c.solver_); }
};

}  // namespace fleetmpc
