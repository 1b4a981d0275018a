# Six drones in a 3 x 2 formation cross a 10 m x 10 m x 3 m hall past two pillars and come back
# (docs/user-guide.md, "Fly my own 6-drone formation in a 10 m hall with two pillars").
#   ./build/src/fleetmpc run config/examples/hall6.yaml --out out/hall6
# Formation spacing 2.5 m = 2.5 d_des (pair_avoidance.d = 1 m): the rule for starts and targets
# of a fleet (docs/user-guide.md, "Fleets"). The pillars stand in the paths of the outer columns,
# at (0, -2.5) and (0, 2.5): those four drones go round them, the middle column flies straight.
name: hall6
duration: 40
# The fleets' settings (as config/arena_*.yaml): kmax 6 for a crowd.
solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 6, zeta: 10.0, sampling_period: 0.1}
pair_avoidance: {a: 3, b: 30, d: 1, lateral_bias: 2, approach_distance: 1.5,
                 pruning: true, pruning_slack: 0.5}
arena: {min: [-5, -5, 0], max: [5, 5, 3], margin: 0.3}   # the hall's walls, floor and ceiling
map:
  spec: hall_pillars.yaml   # relative to this file; made with OctoMap's API at load
  unknown: free             # the pillars alone; the arena above is the walls
  max_distance: 3.5         # >= the field distance the sigmoid needs (the loader says if not)
  sigmoid: {a: 20.0, b: 30.0, d: 0.5}   # keep 0.5 m from the pillars' surfaces
drones:
  # column y = -2.5, 0, 2.5; rows x = -3.75 (front) and -1.25 (back) ... then x = 1.25 and 3.75
  - id: 1
    initial_state: [-3.75, -2.5, 1.5, 0, 0, 0]
    targets:
      - {t: 0,  state: [1.25, -2.5, 1.5, 0, 0, 0]}
      - {t: 20, state: [-3.75, -2.5, 1.5, 0, 0, 0]}
  - id: 2
    initial_state: [-3.75, 0, 1.5, 0, 0, 0]
    targets:
      - {t: 0,  state: [1.25, 0, 1.5, 0, 0, 0]}
      - {t: 20, state: [-3.75, 0, 1.5, 0, 0, 0]}
  - id: 3
    initial_state: [-3.75, 2.5, 1.5, 0, 0, 0]
    targets:
      - {t: 0,  state: [1.25, 2.5, 1.5, 0, 0, 0]}
      - {t: 20, state: [-3.75, 2.5, 1.5, 0, 0, 0]}
  - id: 4
    initial_state: [-1.25, -2.5, 1.5, 0, 0, 0]
    targets:
      - {t: 0,  state: [3.75, -2.5, 1.5, 0, 0, 0]}
      - {t: 20, state: [-1.25, -2.5, 1.5, 0, 0, 0]}
  - id: 5
    initial_state: [-1.25, 0, 1.5, 0, 0, 0]
    targets:
      - {t: 0,  state: [3.75, 0, 1.5, 0, 0, 0]}
      - {t: 20, state: [-1.25, 0, 1.5, 0, 0, 0]}
  - id: 6
    initial_state: [-1.25, 2.5, 1.5, 0, 0, 0]
    targets:
      - {t: 0,  state: [3.75, 2.5, 1.5, 0, 0, 0]}
      - {t: 20, state: [-1.25, 2.5, 1.5, 0, 0, 0]}
