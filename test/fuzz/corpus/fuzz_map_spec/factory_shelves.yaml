# A 20 m x 10 m x 3 m factory hall with three rows of shelves along x (x 2.0 .. 16.9), 2.2 m
# aisles between them and 1.6 m to the long walls, plus a short partition wall near the loading
# end. Shelves are solid boxes 2.5 m long, 0.8 m deep, 2.2 m high with 0.6 m cross gaps,
# standing on the floor (z0 = 0).
resolution: 0.1
bounds: {min: [0, 0, 0], max: [20, 10, 3]}
shapes:
  - {type: shelf_row, origin: [2.0, 1.6], axis: x, count: 5, length: 2.5, depth: 0.8, height: 2.2, gap: 0.6}
  - {type: shelf_row, origin: [2.0, 4.6], axis: x, count: 5, length: 2.5, depth: 0.8, height: 2.2, gap: 0.6}
  - {type: shelf_row, origin: [2.0, 7.6], axis: x, count: 5, length: 2.5, depth: 0.8, height: 2.2, gap: 0.6}
  - {type: wall, from: [18.5, 0.0], to: [18.5, 3.0], thickness: 0.2, z: [0, 3]}
