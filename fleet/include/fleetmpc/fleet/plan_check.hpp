#pragma once
/// The pair part of the plan check before every command (issue 18, item 4), shared by `run` and
/// `serve`: two drones whose predictions at the same stage come nearer than the pair keep-out
/// minus a tolerance both brake to hover (the plan that would take them there is not flown).
/// The map part needs the distance field and lives with the map wiring (src/).
#include <vector>

#include "fleetmpc/fleet/controller.hpp"

namespace fleetmpc {

/// Why a drone's plan is unsafe against another drone's: the first stage (1..stages) at which
/// the two predictions are nearer than the bound; other < 0: no conflict.
struct PairPlanConflict {
  int other = -1;  ///< controller index of the other drone
  int stage = 0;
  double distance = 0.0;  ///< [m] between the two predicted positions at that stage
};

/// Checks every pair of the controller's drones over stages 1..stages of their predictions
/// against `below` [m] (the pair keep-out minus the tolerance; <= 0: nothing is checked). For
/// each drone of a conflicting pair, (*conflicts)[i] names its first conflict (kept when one is
/// already set, so the caller may merge several checks) and (*unsafe)[i] is set. conflicts and
/// unsafe must hold droneCount() entries. Returns the number of conflicting pairs. No allocation.
int checkPairPlans(const FleetController& c, int stages, double below,
                   std::vector<PairPlanConflict>* conflicts, std::vector<char>* unsafe);

}  // namespace fleetmpc
