# The paper's avoidance task (paper_avoidance.yaml, section IV-A) with the obstacle as a pillar in
# a made OctoMap map (config/maps/paper_pillar.yaml: radius 0.1 m at (0, 0)) instead of a point
# carried as states, and the keep-out sigmoid of safe_avoidance.yaml (b = 30, a = 3; the paper's
# b = 3 lets the drone into the sphere). d = 0.9 m from the pillar's surface is 1 m from its
# axis: the same geometry as the point obstacle of safe_avoidance.yaml, which this scenario
# reproduces through the distance field (test: paths within a few cm).
name: paper_avoidance_map
duration: 30.0
solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, sampling_period: 0.1}
map:
  spec: maps/paper_pillar.yaml   # built with OctoMap's API at load (as `fleetmpc map make`)
  unknown: free                  # the pillar alone, no walls at the spec's bounds
  max_distance: 3.5              # >= requiredFieldDistance(a = 3, b = 30, d = 0.9) + a voxel diagonal
  sigmoid: {a: 3.0, b: 30.0, d: 0.9}
  planner: {enabled: false}      # the paper's avoidance by the sigmoid alone, no global path
drones:
  - id: 0
    initial_state: [0, -2, 1, 0, 0, 0]
    weights:
      q: [1, 1, 3, 1, 0, 0]
      r: [1, 1, 1, 1]
    bounds: {umin: [-1, -1, -1, -1], umax: [1, 1, 1, 1], r_slack: 0.001, dummy_floor: 0.03, update_margin: 0.05}
    targets:
      - {t: 0.0,  state: [ 0.2,  2, 1, 0, 0, 0]}
      - {t: 10.0, state: [-0.2, -2, 1, 0, 0, 0]}
      - {t: 20.0, state: [ 0.2,  2, 1, 0, 0, 0]}
