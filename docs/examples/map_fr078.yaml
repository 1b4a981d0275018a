# A real map: an indoor room of building 078, University of Freiburg (fr_078_tidyup.bt, 0.05 m
# voxels). An example that needs a download: the map's licence is not stated, so the repository
# does not ship it (and this file is not under config/). Put fr_078_tidyup.bt (the first commit
# of the public repository pxl-accname/octomap_editing, 410 KB) beside this file, then
#   fleetmpc run docs/examples/map_fr078.yaml --out out/map_fr078
# Without it the run stops at load: "map.file: the map '.../fr_078_tidyup.bt' does not exist".
# One drone weaves between the furniture at 1 m, keeping 0.3 m from everything: a drone of a
# Tello's size (radius 0.1 m; an AR.Drone 2.0's frame would touch within that keep-out).
name: map_fr078
duration: 50.0
solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, sampling_period: 0.1}
pair_avoidance: {approach_distance: 1.0}
map:
  file: fr_078_tidyup.bt
  unknown: free
  volume: [-8, -5, 0, 1.5, 4.5, 2.5]
  max_distance: 2.0
  sigmoid: {a: 20.0, b: 30.0, d: 0.3}
  # Paths keep 0.3 + 0.2 m on the grid (the default margin 0.1 left them 0.36-0.44 m from the
  # clutter, where the plans dipped into the keep-out and the plan check braked: 18 of 20 random
  # pairs arrived, 20 of 20 with 0.2; docs/known-gaps.md).
  planner: {margin: 0.2}
drones:
  - id: 0
    radius: 0.1
    initial_state: [-5.5, -3.2, 1, 0, 0, 0]
    targets:
      - {t: 0.0,  state: [-1.0, -3.0, 1, 0, 0, 0]}
      - {t: 10.0, state: [-0.9, 3.0, 1, 0, 0, 0]}
      - {t: 25.0, state: [-1.0, -3.0, 1, 0, 0, 0]}
      - {t: 38.0, state: [-5.5, -3.2, 1, 0, 0, 0]}
