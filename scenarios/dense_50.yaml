# Dense clutter: 50 parcels dropped on the default cell's table, with piles and stacks.
# Also the settle benchmark for 50 parcels (README, "Measured").
name: dense_50
description: 50 cardboard parcels in dense clutter, UR5e-class arm with suction
seed: 7
parcels:
  count: 50
  drop:
    region:
      x: [0.40, 0.82]
      y: [-0.40, 0.40]
    height: [0.02, 0.25]
