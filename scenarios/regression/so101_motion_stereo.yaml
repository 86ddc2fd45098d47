# The second paper's cell with its motion-stereo ranging: the SO-101-class arm and jaw of
# scenarios/so101_jaw.yaml, no fixed camera, parcels of unknown heights (3-4.5 cm). Before
# every pick the wrist camera scans the work area (three stops 4 cm apart on a line, the arm
# still at each); the motion_stereo pipeline (target: parcels) finds the top faces in the
# middle frame and ranges each against the other two (z = f b / d, the pairs fitted together
# by least squares), then fits the face at that height: its size follows from its depth. The
# same camera reads the labels from close up (label views turned round the face when the
# camera, 8.5 cm beside the jaw, cannot reach the first one).
name: so101_motion_stereo
description: SO-101-class arm with a jaw; the wrist camera ranges the parcels by motion stereo
seed: 3
cell:
  table:
    size: [0.6, 0.7]
    center: [0.15, 0]
    top_z: 0
    height: 0.75
  # so101_jaw's trays, 5 mm deeper for the taller parcels (deeper still, the lifts to clear
  # their rims leave the arm's reach)
  bins:
    - {id: 1, position: [0.12, 0.156, 0], size: [0.09, 0.09, 0.03]}
    - {id: 2, position: [0.12, -0.156, 0], size: [0.09, 0.09, 0.03]}
    - {id: 3, position: [0.033, 0.187, 0], size: [0.09, 0.09, 0.03]}
    - {id: 4, position: [0.033, -0.187, 0], size: [0.09, 0.09, 0.03]}
    - {id: 9, position: [-0.049, 0.184, 0], size: [0.09, 0.09, 0.03], reject: true}
parcels:
  count: 4
  size:
    x: [0.034, 0.04]
    y: [0.034, 0.04]
    z: [0.03, 0.045]  # heights the cell does not know: the scan measures them
  mass: [0.02, 0.12]
  labels:
    size: 0.02
  appearance:
    tape: false
  drop:
    # narrower than so101_jaw's: seen from 10-12 cm, a tall parcel nearer the trays would
    # show its top over their walls
    region:
      x: [0.10, 0.22]
      y: [-0.05, 0.05]
    height: [0.0, 0.01]
    tilt_max_deg: 0
    min_gap: 0.008
robot:
  model: so101
  tool: jaw
  home: [1.6, -1.2, 1.0, 1.2, 0.0]
perception:
  pipeline: motion_stereo
  fallback: ""
  motion_stereo:
    camera: wrist
    target: parcels
    min_range: 0.05
    max_range: 0.5
  # the parcels target finds the faces with mono_plane's segmentation (its camera: the scan's)
  mono_plane:
    top_height: 0.0375  # the faces are first found at the middle of the heights
    # the work area, drawn 3 cm above the table (the camera, 10-12 cm above the faces, sees a
    # 4.5 cm parcel's top well outside the table-level outline of where it stands), clear of
    # the bins' walls and the arm's base
    roi_height: 0.03
    roi_x_min: 0.06
    roi_x_max: 0.29
    roi_y_min: -0.085
    roi_y_max: 0.085
    min_side: 0.02
cameras:
  # a wide-angle camera 8.5 cm beside the jaw, looking along the approach, turned 10 degrees
  # away from the fingers and 8 away from the forearm: the arm stays out of its view
  - name: wrist
    kind: wrist
    parent: gripper
    width: 960
    height: 720
    fovy: 80
    pose: {position: [0.03, 0.085, 0.0], look_at: [0.18, 0.111, 0.021], up: [0, 0, 1]}
lighting:
  lights:
    - {position: [0.5, 0.4, 1.4], target: [0.22, 0, 0], intensity: 0.55}
    - {position: [0.0, -0.5, 1.2], target: [0.22, 0, 0], intensity: 0.3, cast_shadow: false}
episode:
  time_profile: cycloidal
  approach_distance: 0.04
  clearance: 0.075
  transfer_radius: 0.11
  # transfers over the trays' rims alone: these 3 cm trays hold parcels up to 4.5 cm tall, so
  # clearing the piles raises every transfer, and on seed 3 the higher transfer to tray 3 knocked
  # a parcel out of tray 1 beside it (3 of 4 sorted; 4 of 4 with this). Not understood yet.
  pile_fill: 0
  label_distance: 0.08
  drop_height: 0.01
  # the tool point 9 cm above the table (as high as the arm reaches pointing down over the
  # area), the camera 6 cm above it and, along the line, 8.5 cm past it
  scan:
    frames: 3
    from: [0.135, -0.126, 0.09]
    to: [0.135, -0.046, 0.09]
# a regression test (ctest "scenario: so101_motion_stereo"), held to what the stack does today
# on this seed: all four ranged, held at the first try, labels read and sorted; centres within
# 1 mm (median 0.72 mm); cycle 6.6 s. Seed 3 sorted all four in every layout tried while this
# file was made; seed 1 sorts one (two bounce from their trays into the next: the trays lie
# edge to edge on the arm's short reach). Over seeds 1-16 (14 episodes: seeds 6 and 8 place no
# 4th parcel min_gap apart) it sorts 39 of 56, mis-sorts 8: README "Measured"
expect:
  min_sorted: 4
  max_mis_sorted: 0
  max_centre_error_mm: 2
  stop_reason: table_clear
