cameras:
  - name: a
    pose:
      position: [0.6, 0.0, 1.0]
      look_at: [0.6, 0.0, 1.0]
  - name: b
    pose:
      position: [0.6, 0.0, 1.0]
      look_at: [0.6, 0.0, 0.0]
      up: [0, 0, -2]
  - name: c
    pose:
      position: [0.6, 0.0, 1.0]
      up: [1, 0, 0]
robot:
  base:
    look_at: [1, 0, 0]
