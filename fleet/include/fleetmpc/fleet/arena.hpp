#pragma once
#include "fleetmpc/fleet/scenario.hpp"

namespace fleetmpc {

/// Neighbour spacing on the swap circles, in keep-out distances (the fleet issue asks >= 1.5). At
/// 2.5 the pair sigmoid of config/arena_*.yaml (a = 3) between parked neighbours moves a drone
/// off its target by less than a millimetre; at 1.5 by 0.3 m.
constexpr double kCircleSpacing = 2.5;

/// Radius of the antipodal-swap circle for m drones: neighbours start kCircleSpacing keep-out
/// distances apart, and the circle is never smaller than 3 m (tools/make_arena_scenarios.py
/// writes config/arena_circle*.yaml with the same rule).
double circleRadius(int m, double keep_out);

/// Clearance of the circles' arena walls [m]: at +-(radius + this) in x and y.
constexpr double kCircleArenaClearance = 1.5;

/// m drones evenly on a circle at the base's first drone's altitude, each flying to the antipodal
/// point; everything else (solver, pair avoidance, weights, bounds, model, duration, the arena's
/// floor, ceiling, margin and weight) from `base`. The arena's x and y walls stand at
/// +-(radius + kCircleArenaClearance) (tools/make_arena_scenarios.py: the same rule).
Scenario circleScenario(int m, const Scenario& base);

}  // namespace fleetmpc
