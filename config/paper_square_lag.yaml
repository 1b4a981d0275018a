# paper_square with altitude steps, flown on a plant whose vertical rate lags the command by a
# first-order lag of 0.5 s (plant.lag_z), by a controller whose model has that lag (model type
# velocity_lag, 7 states: the vertical rate is observed from the altitude and the command).
# test_scenarios.cpp flies it beside the same plant under the plain velocity model.
name: paper_square_lag
duration: 35.0
solver:
  horizon: 1.0
  stages: 10
  fd_step: 0.001
  kmax: 10
  zeta: 10.0
  sampling_period: 0.1
  max_correctors: 2
drones:
  - id: 0
    model: {type: velocity_lag, tau_z: 0.5, a_z: 0.0, b_z: 1.0, a_psi: 0.0, b_psi: 1.6, a_f: -0.5092, b_f: 1.458, a_s: -0.5092, b_s: 1.458}
    initial_state: [-1, 1, 1, 0, 0, 0]
    weights:
      q: [1, 1, 1, 1, 0, 0]
      r: [1, 1, 1, 1]
      qf: [1, 1, 1, 1, 0, 0]
    bounds:
      umin: [-1, -1, -1, -1]
      umax: [1, 1, 1, 1]
      r_slack: 0.001
      dummy_floor: 0.03
      update_margin: 0.05
    targets:                   # Table I's square, each corner at another altitude
      - {t: 0.0,  state: [-1,  1, 1.0, 0, 0, 0]}
      - {t: 8.4,  state: [-1, -1, 2.0, 0, 0, 0]}
      - {t: 13.4, state: [ 1, -1, 1.0, 0, 0, 0]}
      - {t: 18.4, state: [ 1,  1, 2.0, 0, 0, 0]}
      - {t: 23.4, state: [ 1, -1, 1.0, 0, 0, 0]}
      - {t: 28.4, state: [ 0,  0, 1.5, 0, 0, 0]}
plant:
  lag_z: 0.5                   # s, the same lag the model has
