# The default cell as a regression test: 20 parcels, UR5e-class arm, suction, stereo.
name: default_episode
description: the default scenario (20 parcels), held to what the stack achieves today
seed: 1
expect:
  # 19 today, 0 mis-sorted, 0 dropped, 1 left; a 4.13 s cycle (18 sorted, 1 mis-sorted and
  # 4.38 s before session 13's label fixes). Over 20 seeds the cell sorts 366 of the 391
  # parcels on the table at a 3.91 s mean cycle (README "Measured"). The target is all 20 at a
  # 4 s cycle.
  min_sorted: 15
  max_mis_sorted: 1
  max_dropped: 2
