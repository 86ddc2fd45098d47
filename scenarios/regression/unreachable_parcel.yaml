# An unreachable parcel: parcels dropped out to the table's far edge (x up to 0.98 m), beyond
# the UR5e's reach with the tool pointing down; the cell skips those with the planner's reason
# and sorts the others. The parcels are small (8-10 cm long), so that the cup cannot move far
# enough off a far face's centre toward the base to reach it (with the 5-20 cm parcels of
# seed 3, which this scene ran before session 16, all 6 are now sorted that way).
name: unreachable_parcel
description: 6 small parcels, one beyond the UR5e's reach at the far edge of the table
seed: 6
parcels:
  count: 6
  size: {x: [0.08, 0.1], y: [0.06, 0.08]}
  drop: {region: {x: [0.45, 0.98], y: [-0.2, 0.2]}, height: [0.01, 0.03], tilt_max_deg: 3}
# Today P0003, 0.92 m out, is skipped as unreachable, as it must be, and the 5 others are
# sorted at the first try (README "Measured").
expect:
  min_sorted: 4  # 5 today
  max_mis_sorted: 0
  max_dropped: 0
  max_left: 1
  stop_reason: nothing_pickable
