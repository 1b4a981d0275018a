# Table I of the paper (config/paper_square.yaml's targets): a 2 m square, then the centre.
# `fleetmpc mission config/missions/paper_square.yaml`; state is [x, y, z, psi] or with vx, vy.
name: paper_square
drones:
  - id: 0
    targets:
      - {t: 0.0,  state: [-1,  1, 1, 0, 0, 0]}
      - {t: 8.4,  state: [-1, -1, 1, 0, 0, 0]}
      - {t: 13.4, state: [ 1, -1, 1, 0, 0, 0]}
      - {t: 18.4, state: [ 1,  1, 1, 0, 0, 0]}
      - {t: 23.4, state: [ 1, -1, 1, 0, 0, 0]}
      - {t: 28.4, state: [ 0,  0, 1, 0, 0, 0]}
