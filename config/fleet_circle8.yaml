# Eight AR.Drones evenly on a circle of radius 3 m at z = 1 (neighbours 2.30 m apart) fly to the
# antipodal point at t = 1 s, all through the centre: the fault suite's second fleet
# (test/test_faults.cpp, tools/faults.sh), denser than swap4. Solver, pair_avoidance and service as
# config/fleet_circle20.yaml; served over DDS with config/missions/circle8.yaml.
name: fleet_circle8
duration: 20.0
solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, sampling_period: 0.1}
pair_avoidance: {a: 3, b: 30, d: 1, lateral_bias: 2, approach_distance: 1.5,
                 pruning: true, pruning_slack: 0.5}
drones:
  - id: 0
    initial_state: [3, 0, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [3, 0, 1, 0, 0, 0]}, {t: 1.0, state: [-3, 0, 1, 0, 0, 0]}]
  - id: 1
    initial_state: [2.12132, 2.12132, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [2.12132, 2.12132, 1, 0, 0, 0]}, {t: 1.0, state: [-2.12132, -2.12132, 1, 0, 0, 0]}]
  - id: 2
    initial_state: [0, 3, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [0, 3, 1, 0, 0, 0]}, {t: 1.0, state: [0, -3, 1, 0, 0, 0]}]
  - id: 3
    initial_state: [-2.12132, 2.12132, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [-2.12132, 2.12132, 1, 0, 0, 0]}, {t: 1.0, state: [2.12132, -2.12132, 1, 0, 0, 0]}]
  - id: 4
    initial_state: [-3, 0, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [-3, 0, 1, 0, 0, 0]}, {t: 1.0, state: [3, 0, 1, 0, 0, 0]}]
  - id: 5
    initial_state: [-2.12132, -2.12132, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [-2.12132, -2.12132, 1, 0, 0, 0]}, {t: 1.0, state: [2.12132, 2.12132, 1, 0, 0, 0]}]
  - id: 6
    initial_state: [0, -3, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [0, -3, 1, 0, 0, 0]}, {t: 1.0, state: [0, 3, 1, 0, 0, 0]}]
  - id: 7
    initial_state: [2.12132, -2.12132, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [2.12132, -2.12132, 1, 0, 0, 0]}, {t: 1.0, state: [-2.12132, 2.12132, 1, 0, 0, 0]}]
arena: {min: [-4.5, -4.5, 0], max: [4.5, 4.5, 3]}   # walls 1.5 m beyond the circle
service:
  state_rate: 100.0
  stale_after: 0.3
  state_timeout: 1.0
  watchdog: 0.25
