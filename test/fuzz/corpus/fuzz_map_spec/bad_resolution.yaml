resolution: 1e-6
bounds: {min: [0, 0, 0], max: [2, 2, 2]}
shapes: []
