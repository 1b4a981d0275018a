resolution: 0.1
bounds: {min: [0, 0, 0], max: [2, 2, 2]}
shapes:
  - {type: pillar, center: [1, 1], radius: 0.2}
  - {type: pillar, center: [1, 1], radius: 0.2}
