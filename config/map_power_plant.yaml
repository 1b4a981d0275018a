# A real map: the RotorS power-plant scene (ethz-asl/rotors_simulator, Apache-2.0; 0.25 m voxels,
# 50 m high; test/data/maps/README.md). One drone at 5 m flies east past the tower, south between
# the tower and the boiler house, and back, keeping 1 m from every structure.
name: map_power_plant
duration: 85.0
solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, sampling_period: 0.1}
pair_avoidance: {approach_distance: 1.5}
map:
  file: ../test/data/maps/power_plant.bt
  unknown: free                        # outdoors: what the model does not contain is air
  volume: [-15, -12, 0, 25, 15, 12]
  max_distance: 4.0                    # >= requiredFieldDistance(a = 3, d = 1) + a voxel diagonal
  sigmoid: {a: 3.0, b: 30.0, d: 1.0}
drones:
  - id: 0
    initial_state: [-10, 8, 5, 0, 0, 0]
    targets:
      - {t: 0.0,  state: [15, 8, 5, 0, 0, 0]}
      - {t: 25.0, state: [15, -6, 5, 0, 0, 0]}
      - {t: 40.0, state: [15, 8, 5, 0, 0, 0]}
      - {t: 55.0, state: [-10, 8, 5, 0, 0, 0]}
