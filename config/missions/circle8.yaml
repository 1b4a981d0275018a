# config/fleet_circle8.yaml's targets: every drone to the antipodal point at t = 1 s.
name: circle8
drones:
  - id: 0
    targets: [{t: 0.0, state: [3, 0, 1, 0]}, {t: 1.0, state: [-3, 0, 1, 0]}]
  - id: 1
    targets: [{t: 0.0, state: [2.12132, 2.12132, 1, 0]}, {t: 1.0, state: [-2.12132, -2.12132, 1, 0]}]
  - id: 2
    targets: [{t: 0.0, state: [0, 3, 1, 0]}, {t: 1.0, state: [0, -3, 1, 0]}]
  - id: 3
    targets: [{t: 0.0, state: [-2.12132, 2.12132, 1, 0]}, {t: 1.0, state: [2.12132, -2.12132, 1, 0]}]
  - id: 4
    targets: [{t: 0.0, state: [-3, 0, 1, 0]}, {t: 1.0, state: [3, 0, 1, 0]}]
  - id: 5
    targets: [{t: 0.0, state: [-2.12132, -2.12132, 1, 0]}, {t: 1.0, state: [2.12132, 2.12132, 1, 0]}]
  - id: 6
    targets: [{t: 0.0, state: [0, -3, 1, 0]}, {t: 1.0, state: [0, 3, 1, 0]}]
  - id: 7
    targets: [{t: 0.0, state: [2.12132, -2.12132, 1, 0]}, {t: 1.0, state: [-2.12132, 2.12132, 1, 0]}]
