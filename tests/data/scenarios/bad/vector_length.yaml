cameras:
  - name: top
    pose:
      position: [0.6, 0.0]
      look_at: [0.6, 0.0, 0.0]
      up: [1, 0, 0]
