# config/fleet_circle10.yaml's targets: every drone to the antipodal point at t = 1 s.
name: circle10
drones:
  - id: 0
    targets: [{t: 0.0, state: [5.0, 0.0, 1, 0]}, {t: 1.0, state: [-5.0, -0.0, 1, 0]}]
  - id: 1
    targets: [{t: 0.0, state: [4.0451, 2.9389, 1, 0]}, {t: 1.0, state: [-4.0451, -2.9389, 1, 0]}]
  - id: 2
    targets: [{t: 0.0, state: [1.5451, 4.7553, 1, 0]}, {t: 1.0, state: [-1.5451, -4.7553, 1, 0]}]
  - id: 3
    targets: [{t: 0.0, state: [-1.5451, 4.7553, 1, 0]}, {t: 1.0, state: [1.5451, -4.7553, 1, 0]}]
  - id: 4
    targets: [{t: 0.0, state: [-4.0451, 2.9389, 1, 0]}, {t: 1.0, state: [4.0451, -2.9389, 1, 0]}]
  - id: 5
    targets: [{t: 0.0, state: [-5.0, 0.0, 1, 0]}, {t: 1.0, state: [5.0, -0.0, 1, 0]}]
  - id: 6
    targets: [{t: 0.0, state: [-4.0451, -2.9389, 1, 0]}, {t: 1.0, state: [4.0451, 2.9389, 1, 0]}]
  - id: 7
    targets: [{t: 0.0, state: [-1.5451, -4.7553, 1, 0]}, {t: 1.0, state: [1.5451, 4.7553, 1, 0]}]
  - id: 8
    targets: [{t: 0.0, state: [1.5451, -4.7553, 1, 0]}, {t: 1.0, state: [-1.5451, 4.7553, 1, 0]}]
  - id: 9
    targets: [{t: 0.0, state: [4.0451, -2.9389, 1, 0]}, {t: 1.0, state: [-4.0451, 2.9389, 1, 0]}]
