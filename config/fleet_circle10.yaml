# Ten AR.Drones on a 5 m circle fly to the antipodal point at t = 1 s (all paths cross the
# centre): the 10-drone case of tools/bench_dds.sh and a larger fleet for the service.
name: fleet_circle10
duration: 30.0
solver:
  horizon: 1.0
  stages: 10
  fd_step: 0.001
  kmax: 10
  zeta: 10.0
  sampling_period: 0.1
pair_avoidance: {a: 3.0, b: 30.0, d: 1.0, lateral_bias: 2, approach_distance: 1.5}  # as the other fleets: without the bias drones 8 and 9 deadlock at 0.55 m
arena: {min: [-6.5, -6.5, 0], max: [6.5, 6.5, 3]}   # walls 1.5 m beyond the circle
drones:
  - id: 0
    initial_state: [5.0, 0.0, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [5.0, 0.0, 1, 0, 0, 0]}, {t: 1.0, state: [-5.0, -0.0, 1, 0, 0, 0]}]
  - id: 1
    initial_state: [4.0451, 2.9389, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [4.0451, 2.9389, 1, 0, 0, 0]}, {t: 1.0, state: [-4.0451, -2.9389, 1, 0, 0, 0]}]
  - id: 2
    initial_state: [1.5451, 4.7553, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [1.5451, 4.7553, 1, 0, 0, 0]}, {t: 1.0, state: [-1.5451, -4.7553, 1, 0, 0, 0]}]
  - id: 3
    initial_state: [-1.5451, 4.7553, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [-1.5451, 4.7553, 1, 0, 0, 0]}, {t: 1.0, state: [1.5451, -4.7553, 1, 0, 0, 0]}]
  - id: 4
    initial_state: [-4.0451, 2.9389, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [-4.0451, 2.9389, 1, 0, 0, 0]}, {t: 1.0, state: [4.0451, -2.9389, 1, 0, 0, 0]}]
  - id: 5
    initial_state: [-5.0, 0.0, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [-5.0, 0.0, 1, 0, 0, 0]}, {t: 1.0, state: [5.0, -0.0, 1, 0, 0, 0]}]
  - id: 6
    initial_state: [-4.0451, -2.9389, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [-4.0451, -2.9389, 1, 0, 0, 0]}, {t: 1.0, state: [4.0451, 2.9389, 1, 0, 0, 0]}]
  - id: 7
    initial_state: [-1.5451, -4.7553, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [-1.5451, -4.7553, 1, 0, 0, 0]}, {t: 1.0, state: [1.5451, 4.7553, 1, 0, 0, 0]}]
  - id: 8
    initial_state: [1.5451, -4.7553, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [1.5451, -4.7553, 1, 0, 0, 0]}, {t: 1.0, state: [-1.5451, 4.7553, 1, 0, 0, 0]}]
  - id: 9
    initial_state: [4.0451, -2.9389, 1, 0, 0, 0]
    targets: [{t: 0.0, state: [4.0451, -2.9389, 1, 0, 0, 0]}, {t: 1.0, state: [-4.0451, 2.9389, 1, 0, 0, 0]}]
service:
  state_rate: 100.0
