# The default cell as a regression test: 20 parcels, UR5e-class arm, suction, stereo.
name: default_episode
description: the default scenario (20 parcels), held to what the stack achieves today
seed: 1
expect:
  min_sorted: 17  # 19 today (README "Measured"); the target is all 20 at a 4 s cycle
  max_mis_sorted: 0
  max_dropped: 1
