# Twenty AR.Drones evenly on a circle of radius 7.991 m (neighbours 2.5 d_des apart) fly to the
# antipodal point at t = 1 s, all through the crowded centre: config/arena_circle20.yaml (same
# solver and pair_avoidance; positions copied from it) served over DDS with
# config/missions/circle20.yaml. The e2e test "20-drone circle at 10 Hz" flies it for 60 s.
name: fleet_circle20
duration: 60.0
solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, sampling_period: 0.1}
pair_avoidance: {a: 3, b: 30, d: 1, lateral_bias: 2, approach_distance: 1.5,
                 pruning: true, pruning_slack: 0.5}
arena: {min: [-9.5, -9.5, 0], max: [9.5, 9.5, 3]}   # walls 1.5 m beyond the circle
drones:
  - id: 0
    initial_state: [7.990567, 0, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [7.990567, 0, 1.5, 0, 0, 0]}, {t: 1.0, state: [-7.990567, 0, 1.5, 0, 0, 0]}]
  - id: 1
    initial_state: [7.59948, 2.469221, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [7.59948, 2.469221, 1.5, 0, 0, 0]}, {t: 1.0, state: [-7.59948, -2.469221, 1.5, 0, 0, 0]}]
  - id: 2
    initial_state: [6.464504, 4.696737, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [6.464504, 4.696737, 1.5, 0, 0, 0]}, {t: 1.0, state: [-6.464504, -4.696737, 1.5, 0, 0, 0]}]
  - id: 3
    initial_state: [4.696737, 6.464504, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [4.696737, 6.464504, 1.5, 0, 0, 0]}, {t: 1.0, state: [-4.696737, -6.464504, 1.5, 0, 0, 0]}]
  - id: 4
    initial_state: [2.469221, 7.59948, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [2.469221, 7.59948, 1.5, 0, 0, 0]}, {t: 1.0, state: [-2.469221, -7.59948, 1.5, 0, 0, 0]}]
  - id: 5
    initial_state: [0, 7.990567, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [0, 7.990567, 1.5, 0, 0, 0]}, {t: 1.0, state: [0, -7.990567, 1.5, 0, 0, 0]}]
  - id: 6
    initial_state: [-2.469221, 7.59948, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [-2.469221, 7.59948, 1.5, 0, 0, 0]}, {t: 1.0, state: [2.469221, -7.59948, 1.5, 0, 0, 0]}]
  - id: 7
    initial_state: [-4.696737, 6.464504, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [-4.696737, 6.464504, 1.5, 0, 0, 0]}, {t: 1.0, state: [4.696737, -6.464504, 1.5, 0, 0, 0]}]
  - id: 8
    initial_state: [-6.464504, 4.696737, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [-6.464504, 4.696737, 1.5, 0, 0, 0]}, {t: 1.0, state: [6.464504, -4.696737, 1.5, 0, 0, 0]}]
  - id: 9
    initial_state: [-7.59948, 2.469221, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [-7.59948, 2.469221, 1.5, 0, 0, 0]}, {t: 1.0, state: [7.59948, -2.469221, 1.5, 0, 0, 0]}]
  - id: 10
    initial_state: [-7.990567, 0, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [-7.990567, 0, 1.5, 0, 0, 0]}, {t: 1.0, state: [7.990567, 0, 1.5, 0, 0, 0]}]
  - id: 11
    initial_state: [-7.59948, -2.469221, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [-7.59948, -2.469221, 1.5, 0, 0, 0]}, {t: 1.0, state: [7.59948, 2.469221, 1.5, 0, 0, 0]}]
  - id: 12
    initial_state: [-6.464504, -4.696737, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [-6.464504, -4.696737, 1.5, 0, 0, 0]}, {t: 1.0, state: [6.464504, 4.696737, 1.5, 0, 0, 0]}]
  - id: 13
    initial_state: [-4.696737, -6.464504, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [-4.696737, -6.464504, 1.5, 0, 0, 0]}, {t: 1.0, state: [4.696737, 6.464504, 1.5, 0, 0, 0]}]
  - id: 14
    initial_state: [-2.469221, -7.59948, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [-2.469221, -7.59948, 1.5, 0, 0, 0]}, {t: 1.0, state: [2.469221, 7.59948, 1.5, 0, 0, 0]}]
  - id: 15
    initial_state: [0, -7.990567, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [0, -7.990567, 1.5, 0, 0, 0]}, {t: 1.0, state: [0, 7.990567, 1.5, 0, 0, 0]}]
  - id: 16
    initial_state: [2.469221, -7.59948, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [2.469221, -7.59948, 1.5, 0, 0, 0]}, {t: 1.0, state: [-2.469221, 7.59948, 1.5, 0, 0, 0]}]
  - id: 17
    initial_state: [4.696737, -6.464504, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [4.696737, -6.464504, 1.5, 0, 0, 0]}, {t: 1.0, state: [-4.696737, 6.464504, 1.5, 0, 0, 0]}]
  - id: 18
    initial_state: [6.464504, -4.696737, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [6.464504, -4.696737, 1.5, 0, 0, 0]}, {t: 1.0, state: [-6.464504, 4.696737, 1.5, 0, 0, 0]}]
  - id: 19
    initial_state: [7.59948, -2.469221, 1.5, 0, 0, 0]
    targets: [{t: 0.0, state: [7.59948, -2.469221, 1.5, 0, 0, 0]}, {t: 1.0, state: [-7.59948, 2.469221, 1.5, 0, 0, 0]}]
service:
  state_rate: 100.0
  stale_after: 0.3
  state_timeout: 1.0
  watchdog: 0.25
