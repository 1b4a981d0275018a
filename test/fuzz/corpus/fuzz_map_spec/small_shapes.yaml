resolution: 0.25
bounds: {min: [0, 0, 0], max: [2, 2, 2]}
shapes:
  - {type: box, min: [0.5, 0.5, 0], max: [1, 1, 1]}
  - {type: wall, from: [0, 1.8], to: [2, 1.8], thickness: 0.3}
  - {type: shelf_row, origin: [0.1, 0.1], axis: y, count: 2, length: 0.5, depth: 0.3, height: 0.5, gap: 0.2}
