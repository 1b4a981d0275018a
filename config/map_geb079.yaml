# A real map: the corridor of building 079, University of Freiburg (OctoMap's geb079.bt, BSD;
# test/data/maps/README.md). One drone flies down the 2 m wide corridor at 1 m and back, keeping
# 0.3 m from walls, doors and furniture: at x = 6-6.7 m something stands in the corridor and
# leaves 0.4-0.6 m of clearance on the centre line (a 0.5 m keep-out there made the continuation
# lose the solution on the way back). The scan leaves unobserved holes inside the corridor, so
# unknown space is free here (with unknown: occupied no point of the corridor is 0.5 m clear);
# the corridor is closed at x = 11 m (a door in the scan), so the far waypoint is x = 9 m.
# The 0.3 m keep-out is for a drone of a Tello's size (radius 0.1 m): an AR.Drone 2.0's frame
# (0.26 m from its centre) would touch within it (docs/safety.md).
name: map_geb079
duration: 40.0
solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, sampling_period: 0.1}
pair_avoidance: {approach_distance: 1.5}
map:
  file: ../test/data/maps/geb079.bt
  unknown: free
  volume: [-7, -2, -0.3, 12, 2, 2.8]   # the corridor's first 19 m
  max_distance: 3.0
  sigmoid: {a: 20.0, b: 30.0, d: 0.3}
drones:
  - id: 0
    radius: 0.1
    initial_state: [-5, 0, 1, 0, 0, 0]
    targets:
      - {t: 0.0,  state: [9, 0, 1, 0, 0, 0]}
      - {t: 20.0, state: [-4, -0.1, 1.2, 0, 0, 0]}
