# The second paper's kind of cell: a 5-DOF servo arm (SO-101 class) with a jaw gripper, small
# QR-labelled parcels, a fixed top camera and a wrist camera, four sorting areas.
name: so101_jaw
description: SO-101-class arm with a jaw, small parcels, top and wrist cameras, four bins
seed: 3
cell:
  table:
    size: [0.5, 0.7]
    center: [0.22, 0]
    top_z: 0
    height: 0.75
  bins:
    - {id: 1, position: [0.05, 0.24, 0], size: [0.10, 0.10, 0.04]}
    - {id: 2, position: [0.05, -0.24, 0], size: [0.10, 0.10, 0.04]}
    - {id: 3, position: [0.17, 0.26, 0], size: [0.10, 0.10, 0.04]}
    - {id: 4, position: [0.17, -0.26, 0], size: [0.10, 0.10, 0.04]}
    - {id: 9, position: [-0.08, 0.20, 0], size: [0.10, 0.10, 0.04], reject: true}
parcels:
  count: 6
  size:
    x: [0.025, 0.05]
    y: [0.025, 0.045]
    z: [0.02, 0.04]
  mass: [0.02, 0.12]
  labels:
    size: 0.025
  appearance:
    tape: false
  drop:
    region:
      x: [0.16, 0.28]
      y: [-0.12, 0.12]
    height: [0.01, 0.08]
robot:
  model: so101
  tool: jaw
cameras:
  - name: top
    kind: fixed
    width: 1280
    height: 720
    fovy: 45
    pose: {position: [0.22, 0, 0.62], look_at: [0.22, 0, 0], up: [1, 0, 0]}
  - name: wrist
    kind: wrist
    parent: gripper
    width: 640
    height: 480
    fovy: 60
    pose: {position: [0.03, 0.05, 0.0], look_at: [0.18, 0.0, -0.03], up: [0, 0, 1]}
lighting:
  lights:
    - {position: [0.5, 0.4, 1.4], target: [0.22, 0, 0], intensity: 0.55}
    - {position: [0.0, -0.5, 1.2], target: [0.22, 0, 0], intensity: 0.3, cast_shadow: false}
