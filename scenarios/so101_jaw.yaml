# The second paper's kind of cell: a 5-DOF servo arm (SO-101 class) with a jaw gripper, small
# QR-labelled parcels, a fixed top camera and a wrist camera, four sorting areas.
name: so101_jaw
description: SO-101-class arm with a jaw, small parcels, top and wrist cameras, four bins
seed: 1
cell:
  table:
    size: [0.6, 0.7]
    center: [0.15, 0]
    top_z: 0
    height: 0.75
  # four areas and the reject bin on an arc 19-20 cm around the base (52, 80 and 105 deg):
  # where the arm still reaches top-down 7.5 cm above the table (twinpick's SO-101: 10-22 cm
  # out at that height; its base turns +-110 deg), clear of the parcels in front of it; shallow
  # trays (2.5 cm walls), so that the transfers, 7.5 cm up, carry a parcel clear of their rims
  # (and, turning 11 cm from the base: episode.transfer_radius, of what is sorted in them)
  bins:
    - {id: 1, position: [0.12, 0.156, 0], size: [0.09, 0.09, 0.025]}
    - {id: 2, position: [0.12, -0.156, 0], size: [0.09, 0.09, 0.025]}
    - {id: 3, position: [0.033, 0.187, 0], size: [0.09, 0.09, 0.025]}
    - {id: 4, position: [0.033, -0.187, 0], size: [0.09, 0.09, 0.025]}
    - {id: 9, position: [-0.049, 0.184, 0], size: [0.09, 0.09, 0.025], reject: true}
parcels:
  count: 4
  size:
    x: [0.034, 0.04]
    y: [0.034, 0.04]
    z: [0.04, 0.04]  # one height: the top camera's monocular ranging knows it
  mass: [0.02, 0.12]
  labels:
    size: 0.02
  appearance:
    tape: false
  drop:
    region:
      x: [0.11, 0.21]
      y: [-0.065, 0.065]
    height: [0.0, 0.01]
    tilt_max_deg: 0
    min_gap: 0.008  # apart, as the second paper's parcels lie, with room for the jaw's fingers
robot:
  model: so101
  tool: jaw
  # parked turned to the left, out of the top camera's view of the parcels
  home: [1.6, -1.2, 1.0, 1.2, 0.0]
perception:
  pipeline: mono_plane
  fallback: ""
  mono_plane:
    camera: top
    top_height: 0.04
    # the work area: the drop region with room for the top faces' perspective and a push,
    # clear of the bins (a blob cut by its edge is flagged, not measured)
    roi_x_min: 0.07
    roi_x_max: 0.28
    roi_y_min: -0.106
    roi_y_max: 0.106
    min_side: 0.02
cameras:
  - name: top
    kind: fixed
    width: 1280
    height: 720
    fovy: 45
    pose: {position: [0.18, 0, 0.62], look_at: [0.18, 0, 0], up: [1, 0, 0]}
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
episode:
  # smooth ramps: this is also the hardware path's twin (twinpick deploy), and its seed-1
  # episode sorts all 4 with them (3 with time_optimal; over seeds 1-16 both sorted 37 of 56
  # before the QR corner refinement, in 5.5-6.1 s cycles against 3.8-4.4 s: README "Measured")
  time_profile: cycloidal
  approach_distance: 0.04
  clearance: 0.075
  transfer_radius: 0.11
  label_distance: 0.10
  drop_height: 0.01
# a regression test (ctest "scenario: so101_jaw"), held to what the stack does today on this
# seed: all four sorted (README "Measured": over seeds 1-16 it sorts 61-66 %; what it loses is
# a second parcel dropped into a tray that already holds one: it tips off the first and out of
# the 2.5 cm tray). The second paper's target is all of them
expect:
  min_sorted: 4
  max_mis_sorted: 0
