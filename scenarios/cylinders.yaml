# The second paper's workpieces: flat cylinders (about Ø 60 mm x 10 mm discs) with QR labels on
# their top caps, on the default cell.
name: cylinders
description: QR-labelled discs (the second paper's cylindrical workpieces) on the default cell
seed: 5
parcels:
  count: 12
  shapes: {box: 0, cylinder: 1}
  size:
    x: [0.05, 0.07]
    y: [0.05, 0.07]
    z: [0.01, 0.02]
  density: [300, 900]
  labels:
    size: 0.04
  drop:
    height: [0.01, 0.2]
    tilt_max_deg: 10
perception:
  # discs 50 mm across (found about 10 mm short) are smaller than the default cell's parcels
  depth_clusters: {min_long_side: 0.035, min_height: 0.006, plane_max_offset: 0.008}
