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
# Today 6 of 8 are sorted; 2 are left when nothing more is seen as pickable. Two of the picks
# were planned from quadrilaterals 34 mm off the true top face, and still held (median centre
# error 3.5 mm). With the cycloidal profile, 7 were sorted at 3 mm: its slower picks left the
# table in another state.
expect:
  min_sorted: 6
  max_mis_sorted: 0
  max_dropped: 0
  max_centre_error_mm: 4
