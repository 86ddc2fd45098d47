# The default cell as a regression test: 20 parcels, UR5e-class arm, suction, stereo.
name: default_episode
description: the default scenario (20 parcels), held to what the stack achieves today
seed: 1
expect:
  # 18 today, 0 mis-sorted, 2 dropped: one lost from the cup into the reject bin and later
  # knocked out of it to the floor, one skipped as unreachable and pushed off the table by a
  # later transfer (report.json's moves); a 4.03 s cycle. Before session 9: 18, 1 mis-sorted,
  # 1 dropped, 4.40 s. Over 20 seeds the cell sorts 353 of the 391 parcels on the table
  # (README "Measured"). The target is all 20 at a 4 s cycle.
  min_sorted: 15
  max_mis_sorted: 1
  max_dropped: 2
