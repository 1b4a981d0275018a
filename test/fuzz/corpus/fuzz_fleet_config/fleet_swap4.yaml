# Four AR.Drones on the corners of a 4 m square swap diagonally: all four paths cross the centre,
# so only the pairwise avoidance (DESIGN.md section 3) keeps them apart. Served over DDS with
# config/missions/swap4.yaml; `fleetmpc run` on this file flies the same targets without DDS.
name: fleet_swap4
duration: 20.0
solver:
  horizon: 1.0
  stages: 10
  fd_step: 0.001
  kmax: 10
  zeta: 10.0
  sampling_period: 0.1
  max_correctors: 2      # Newton correctors: the symmetric crossing is a bifurcation
# d = d_des [m]; right-hand-rule bias and carrot as config/arena_swap4.yaml (the symmetric
# crossing deadlocks without a bias; DDS timing breaks the symmetry differently every run).
pair_avoidance: {a: 3.0, b: 30.0, d: 1.0, lateral_bias: 2, approach_distance: 1.5}
drones:
  - id: 1
    initial_state: [-2, -2, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [-2, -2, 1, 0, 0, 0]}, {t: 1.0, state: [2, 2, 1, 0, 0, 0]}]
  - id: 2
    initial_state: [2, -2, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [2, -2, 1, 0, 0, 0]}, {t: 1.0, state: [-2, 2, 1, 0, 0, 0]}]
  - id: 3
    initial_state: [2, 2, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [2, 2, 1, 0, 0, 0]}, {t: 1.0, state: [-2, -2, 1, 0, 0, 0]}]
  - id: 4
    initial_state: [-2, 2, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [-2, 2, 1, 0, 0, 0]}, {t: 1.0, state: [2, -2, 1, 0, 0, 0]}]
service:
  state_rate: 100.0
  stale_after: 0.3
  state_timeout: 1.0
  watchdog: 0.25
