# The first paper's binocular cell: a 6-DOF arm, the fixed stereo pair, stereo_quad (Harris,
# Canny, chain-code quadrilaterals, triangulation, grasp pose) on a few loosely dropped parcels.
name: paper1_binocular
description: UR5e with suction, stereo_quad on the stereo pair, 8 parcels in a loose layer
seed: 11
parcels:
  count: 8
  drop: {height: [0.01, 0.05], tilt_max_deg: 5}
perception:
  pipeline: stereo_quad
  fallback: ""
# Today all 8 are picked and sorted (median centre error 1.7 mm). P0005 leans on P0004 with its
# label on a side face (ground truth: label "up": false); until the QR reader placed decoded
# symbols by their finder patterns (session 13) the wrist view read no label on it, and it went
# to the reject bin, which the evaluator counts as mis-sorted. Before stereo_quad took its faces'
# corner depths from their pixels, that parcel was never seen as pickable and was left (6 sorted
# at 3.5 mm before the plane checks, 7 at 2.3 mm with them). One parcel of slack on sorting.
expect:
  min_sorted: 7
  max_mis_sorted: 0
  max_dropped: 0
  max_centre_error_mm: 4
