# Arena walls (safety issue: a target under the floor was flown). A 6 m x 6 m x 3 m box with the
# default 0.3 m margin: drone 1 parks 0.4 m from drone 0, whose pair sigmoid pushes drone 0
# towards the +x wall (without the wall term it settles 3.0 m out, on the wall at 3 m); drones 2
# and 3 step 2.2 m down to the shrunk floor and up to the shrunk ceiling, drone 4 5.3 m along x
# to the shrunk +x wall (an overshoot-prone step). The wall term
# (BoxWallCost, arena.wall_weight) keeps the plans and the flights inside: test_fleet.cpp,
# README (arena).
name: arena_walls
duration: 15.0
solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, sampling_period: 0.1}
pair_avoidance: {a: 3.0, b: 30.0, d: 1.0}
arena: {min: [-3, -3, 0], max: [3, 3, 3], margin: 0.3}
drones:
  - id: 0
    initial_state: [2.4, 0, 1.5, 0, 0, 0]
    targets: [{t: 0, state: [2.4, 0, 1.5, 0, 0, 0]}]
  - id: 1
    initial_state: [-1.5, 0, 1.5, 0, 0, 0]
    targets: [{t: 0, state: [2.0, 0, 1.5, 0, 0, 0]}]
  - id: 2
    initial_state: [-2, 2.2, 2.5, 0, 0, 0]
    targets: [{t: 0, state: [-2, 2.2, 0.3, 0, 0, 0]}]
  - id: 3
    initial_state: [2, 2.2, 0.5, 0, 0, 0]
    targets: [{t: 0, state: [2, 2.2, 2.7, 0, 0, 0]}]
  - id: 4
    initial_state: [-2.6, -1.5, 0.8, 0, 0, 0]
    targets: [{t: 0, state: [2.7, -1.5, 0.8, 0, 0, 0]}]
