# config/fleet_swap4.yaml's targets: the four drones swap diagonal corners at t = 1 s.
name: swap4
drones:
  - id: 1
    targets: [{t: 0.0, state: [-2, -2, 1, 0]}, {t: 1.0, state: [2, 2, 1, 0]}]
  - id: 2
    targets: [{t: 0.0, state: [2, -2, 1, 0]}, {t: 1.0, state: [-2, 2, 1, 0]}]
  - id: 3
    targets: [{t: 0.0, state: [2, 2, 1, 0]}, {t: 1.0, state: [-2, -2, 1, 0]}]
  - id: 4
    targets: [{t: 0.0, state: [-2, 2, 1, 0]}, {t: 1.0, state: [2, -2, 1, 0]}]
