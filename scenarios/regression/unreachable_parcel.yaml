# An unreachable parcel: parcels dropped out to the table's far edge (x up to 0.98 m), beyond
# the UR5e's reach with the tool pointing down; the cell skips those with the planner's reason
# and sorts the others.
name: unreachable_parcel
description: 6 parcels, some beyond the UR5e's reach at the far edge of the table
seed: 3
parcels:
  count: 6
  drop: {region: {x: [0.45, 0.98], y: [-0.2, 0.2]}, height: [0.01, 0.03], tilt_max_deg: 3}
# Today the two far parcels are skipped as unreachable, as they must be, and 2 of the 4
# reachable ones are sorted, after retries (README "Measured").
expect:
  min_sorted: 1  # 4 today (3 and 1 mis-sorted, a face-up label not read, before session 13's label fixes)
  max_mis_sorted: 1
  max_dropped: 0
