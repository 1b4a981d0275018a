# Position-control experiment of the paper (section III-A, Table I, Fig. 5): a 2 m square in the
# xy-plane in five phases, then back to the centre. Paper weights and solver settings.
name: paper_square
duration: 35.0
duration: 36
solver:
  horizon: 1.0         # T [s]
  stages: 10           # N (nhor)
  fd_step: 0.001       # h [s]
  kmax: 10             # GMRES iterations per update (it_max)
  zeta: 10.0           # continuation parameter (alpha in the paper)
  sampling_period: 0.1 # control period dt [s]
  max_correctors: 2    # Newton correctors after a step (not in the paper; see README)
drones:
  - id: 0
    model: {a_z: 0.0, b_z: 1.0, a_psi: 0.0, b_psi: 1.6, a_f: -0.5092, b_f: 1.458, a_s: -0.5092, b_s: 1.458}
    initial_state: [-1, 1, 1, 0, 0, 0]
    weights:
      q: [1, 1, 1, 1, 0, 0]    # eq. (8)
      r: [1, 1, 1, 1]          # printed R is garbled; identity as in DESIGN.md
      qf: [1, 1, 1, 1, 0, 0]   # terminal weight = Q
    bounds:
      umin: [-1, -1, -1, -1]
      umax: [1, 1, 1, 1]
      r_slack: 0.001           # paper's slack penalty
      dummy_floor: 0.03
      update_margin: 0.05
    targets:                   # Table I
      - {t: 0.0,  state: [-1,  1, 1, 0, 0, 0]}
      - {t: 8.4,  state: [-1, -1, 1, 0, 0, 0]}
      - {t: 13.4, state: [ 1, -1, 1, 0, 0, 0]}
      - {t: 18.4, state: [ 1,  1, 1, 0, 0, 0]}
      - {t: 23.4, state: [ 1, -1, 1, 0, 0, 0]}
      - {t: 28.4, state: [ 0,  0, 1, 0, 0, 0]}
