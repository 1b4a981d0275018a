# Two pillars (radius 0.15 m, floor to ceiling) in a 10 m x 10 m x 3 m hall, for hall6.yaml
# (docs/user-guide.md, "Fly my own 6-drone formation"). Only the pillars are mapped: hall6.yaml
# reads this spec with `unknown: free`, and its `arena:` keeps the drones off walls and floor.
resolution: 0.05
bounds: {min: [-5, -5, 0], max: [5, 5, 3]}
shapes:
  - {type: pillar, center: [0, -2.5], radius: 0.15, z: [0, 3]}
  - {type: pillar, center: [0, 2.5], radius: 0.15, z: [0, 3]}
