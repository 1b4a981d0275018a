# The paper's obstacle (section IV-A, Fig. 7: "a stand in the centre of the circle" at (0, 0)) as
# a thin vertical pillar from floor to ceiling in a 6 m x 6 m x 3 m arena. The field measures to
# the pillar's surface, so with a 0.1 m radius a keep-out d of 1 m from the surface is 1.1 m from
# the axis (the point-obstacle scenario keeps 1 m from the centre).
# Outside these bounds everything is unknown: with the default unknown = occupied the arena's
# floor, ceiling and side faces act as walls; fly with unknown: free to see the pillar alone.
resolution: 0.05
bounds: {min: [-3, -3, 0], max: [3, 3, 3]}
shapes:
  - {type: pillar, center: [0, 0], radius: 0.1, z: [0, 3]}
