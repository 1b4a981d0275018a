# Collision-avoidance experiment of the paper (section IV-A, Fig. 7-8): the drone flies to the
# other side of an obstacle at (0, 0, 1) three times. Sigmoid cost eq. (13) with a = 6, b = 3,
# d_des = 1 m; q_z = 3. The obstacle moves at 0.05 m/s along x and is carried as states
# (position, velocity) so that the controller predicts it over the horizon (paper section IV-A).
name: paper_avoidance_moving
duration: 30.0
solver: {horizon: 1.0, stages: 10, fd_step: 0.001, kmax: 10, zeta: 10.0, sampling_period: 0.1}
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
obstacles:
  - position: [-0.75, 0, 1]
    velocity: [0.05, 0, 0]
    sigmoid: {a: 6.0, b: 3.0, d: 1.0}
