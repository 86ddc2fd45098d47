# The default cell as a regression test: 20 parcels, UR5e-class arm, suction, stereo.
name: default_episode
description: the default scenario (20 parcels), held to what the stack achieves today
seed: 1
expect:
  # 17 today, 1 mis-sorted (skipped, knocked into the reject bin), 1 dropped (released onto
  # the reject bin's pile, and off it). With the cycloidal profile this seed sorted 19; over 20
  # seeds the two profiles sort 341 and 347 of 400, a difference within the seed-to-seed spread
  # (README "Measured"). The target is all 20 at a 4 s cycle.
  min_sorted: 15
  max_mis_sorted: 1
  max_dropped: 2
