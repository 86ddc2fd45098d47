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
# Today 7 of 8 are sorted (median centre error 2.3 mm); 1 is left when nothing more is seen as
# pickable. Before stereo_quad checked each face against its pixels (and re-triangulated faces
# whose corners the right view placed a pixel off), 6 were sorted at 3.5 mm, two of them picked
# from quadrilaterals 34 mm off the true top face.
expect:
  min_sorted: 7
  max_mis_sorted: 0
  max_dropped: 0
  max_centre_error_mm: 4
