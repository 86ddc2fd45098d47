perception:
  motion_stereo:
    target: all
episode:
  scan:
    frames: 3
    from: [0.5, 0, 0.4]
    to: [0.5, 0.002, 0.3]
