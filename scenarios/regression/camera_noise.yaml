# Camera noise and lens distortion on every camera (the rig is calibrated with them).
name: camera_noise
description: 8 parcels, Gaussian pixel noise sigma 4 and radial distortion on all cameras
seed: 9
parcels:
  count: 8
  drop: {height: [0.01, 0.05], tilt_max_deg: 5}
cameras:
  - {name: stereo, kind: stereo, pose: {position: [0.52, 0.06, 1.15], look_at: [0.52, 0.06, 0], up: [1, 0, 0]},
     baseline: 0.12, noise_sigma: 4, distortion: {k1: -0.05, k2: 0.01}}
  - {name: top, kind: fixed, pose: {position: [0.52, 0, 1.25], look_at: [0.52, 0, 0], up: [1, 0, 0]},
     noise_sigma: 4, distortion: {k1: -0.05, k2: 0.01}}
  - {name: wrist, kind: wrist, pose: {position: [0, -0.075, 0.02]}, fovy: 60, noise_sigma: 4,
     distortion: {k1: -0.05, k2: 0.01}}
expect:
  min_sorted: 7  # 8 today (5 while depth_clusters flagged the noise as a calibration mismatch)
  max_mis_sorted: 0
  max_dropped: 0
  # (nothing_pickable before session 25: a blob of SGBM mismatches in the noise, 44 mm over the
  # table's far edge, in one look; faces left now need a second look to see them again)
  stop_reason: table_clear
