# The default cell as a regression test: 20 parcels, UR5e-class arm, suction, stereo.
name: default_episode
description: the default scenario (20 parcels), held to what the stack achieves today
seed: 1
expect:
  # 18 today, 1 mis-sorted (a face-up label the label view did not read), 0 dropped, 1 left;
  # a 4.38 s cycle (19 sorted, 0 mis-sorted, 1 dropped and 4.13 s at a8c6af1). Over 20 seeds
  # the cell sorts 355 of the 391 parcels on the table at a 3.91 s mean cycle (README
  # "Measured"). The target is all 20 at a 4 s cycle.
  min_sorted: 15
  max_mis_sorted: 1
  max_dropped: 2
