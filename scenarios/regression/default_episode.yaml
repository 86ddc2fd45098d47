# The default cell as a regression test: 20 parcels, UR5e-class arm, suction, stereo.
name: default_episode
description: the default scenario (20 parcels), held to what the stack achieves today
seed: 1
expect:
  # 18 today (17 before the depth_clusters precision work), 1 mis-sorted (lost from the cup
  # into another bin), 1 dropped (lost from the cup into the reject bin, then knocked out of
  # its pile during pick 17's approach: report.json's moves). With the cycloidal profile this
  # seed sorted 19; over 20 seeds the two profiles sort 341 and 347 of 400, 351 since the
  # precision work, differences within the seed-to-seed spread (README "Measured"). The target
  # is all 20 at a 4 s cycle.
  min_sorted: 15
  max_mis_sorted: 1
  max_dropped: 2
