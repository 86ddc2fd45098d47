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
  # discs 50 mm across are smaller than the default cell's parcels; their tops stand 10-20 mm up
  # (under the default min_height), and the plain table gives too few points for the plane
  # search under a layer of them: a plane 8 mm off the cell's table height at most (the default
  # 3 cm takes their tops for the table). 6 of the 12 sorted (README "Measured").
  depth_clusters: {min_long_side: 0.035, min_height: 0.006, plane_max_offset: 0.008}
