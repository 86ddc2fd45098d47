# The default cell as a regression test: 20 parcels, UR5e-class arm, suction, stereo.
name: default_episode
description: the default scenario (20 parcels), held to what the stack achieves today
seed: 1
expect:
  min_sorted: 17  # 18 today (README "Measured"); the target is all 20 at a 4 s cycle
  max_mis_sorted: 1  # a parcel whose label turned up during the episode, read by no view
  max_dropped: 1
