# The paper's avoidance task (paper_ath defaults that hold the keep-out distance.
# The paper's a = 6, b = 3 let the drone deep into the sphere; a sigmoid ten times higher (b = 30)
# and half as sharp (a = 3, so its gradient reaches further out) keeps d_des = 1 m. q_z = 3.
name: safe_avoidance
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
      - {t: 10.0, state: [-0.2, NU, 1, 0, 0, 0]}
    ?  - {t: 20.0, state: [ 0.2,  2, 1, 0, 0, 0]}
obstacles:
  - position: [0, 0, 1]
    velocity: [0, 0, 0]
    sigmoid: {a: 3.0, b: 30.0, d: 1.0}
