# Cylinders: the second paper's disc-shaped workpieces with QR labels on their tops.
name: cylinders_sort
description: 8 QR-labelled discs 50-70 mm across on the default cell
seed: 5
parcels:
  count: 8
  shapes: {box: 0, cylinder: 1}
  size: {x: [0.055, 0.07], y: [0.055, 0.07], z: [0.02, 0.03]}
  density: [300, 900]
  labels: {size: 0.04}
  drop: {height: [0.01, 0.1], tilt_max_deg: 5}
perception:
  # a sparse table: the textureless table gives 10-15 % of stereo points below it, which the
  # default (0.1) takes for a wrong calibration; discs 55 mm across are smaller than the default
  # cell's parcels; their tops stand 20-30 mm up, just over the default min_height (0.02)
  depth_clusters: {max_below_fraction: 0.3, min_long_side: 0.035, min_height: 0.012}
# depth_clusters finds the discs as round faces (7 of 8 in the first look: the eighth leans on
# another), and the suction pad seals on their cores (sim/scene.cc): all 8 sorted at the first
# try (README "Measured"). Before, none was sorted.
expect:
  min_sorted: 7
  max_mis_sorted: 0
  max_dropped: 1
