# Every field of a scenario, each at its default: must load equal to default_scenario().
# Regenerate with to_yaml(default_scenario()) when a field is added (scenario_test checks it).
name: "default"
description: ""
seed: 1
cell:
  table:
    size: [0.8, 1.2]
    center: [0.6, 0]
    top_z: 0
    height: 0.75
  bins:
    - id: 1
      label: "BIN:1"
      position: [-0.02, 0.55, 0]
      size: [0.4, 0.35, 0.15]
      reject: false
    - id: 2
      label: "BIN:2"
      position: [-0.02, -0.55, 0]
      size: [0.4, 0.35, 0.15]
      reject: false
    - id: 3
      label: "BIN:3"
      position: [-0.45, 0.4, 0]
      size: [0.4, 0.35, 0.15]
      reject: false
    - id: 4
      label: "BIN:4"
      position: [-0.45, -0.4, 0]
      size: [0.4, 0.35, 0.15]
      reject: true
parcels:
  count: 20
  size:
    x: [0.08, 0.2]
    y: [0.06, 0.15]
    z: [0.04, 0.1]
  density: [100, 400]
  shapes:
    box: 1
    cylinder: 0
  labels:
    mode: qr
    payload: "BIN:{bin};ID:{id}"
    size: 0.05
    unreadable_fraction: 0
  appearance:
    palette: cardboard
    texture: true
    tape: true
  drop:
    region:
      x: [0.32, 0.72]
      y: [-0.32, 0.32]
    height: [0.02, 0.3]
    tilt_max_deg: 20
    min_gap: 0
  settle:
    max_time: 6
    linear_tol: 0.005
    angular_tol: 0.05
    hold_time: 0.25
    cache: true
robot:
  model: "ur5e"
  base:
    position: [0, 0, 0]
    rpy: [0, 0, 0]
  tool: suction
  suction:
    cup_diameter: 0.04
    vacuum_kpa: 60
  home: []
cameras:
  - name: "stereo"
    kind: stereo
    pose:
      position: [0.52, 0.06, 1.15]
      rpy: [0, 0, 0]
      look_at: [0.52, 0.06, 0]
      up: [1, 0, 0]
    width: 1280
    height: 720
    fovy: 45
    baseline: 0.12
    noise_sigma: 0
    distortion:
      k1: 0
      k2: 0
  - name: "top"
    kind: fixed
    pose:
      position: [0.52, 0, 1.25]
      rpy: [0, 0, 0]
      look_at: [0.52, 0, 0]
      up: [1, 0, 0]
    width: 1280
    height: 720
    fovy: 45
    noise_sigma: 0
    distortion:
      k1: 0
      k2: 0
  - name: "wrist"
    kind: wrist
    pose:
      position: [0, -0.075, 0.02]
      rpy: [0, 0, 0]
    parent: ""
    width: 1280
    height: 720
    fovy: 60
    noise_sigma: 0
    distortion:
      k1: 0
      k2: 0
lighting:
  lights:
    - position: [1, 0.6, 2.2]
      target: [0.52, 0, 0]
      directional: false
      intensity: 0.55
      cast_shadow: true
    - position: [0.1, -0.7, 1.8]
      target: [0.52, 0, 0]
      directional: false
      intensity: 0.3
      cast_shadow: false
  ambient: 0.25
  randomize:
    intensity: 0
    position: 0
render:
  backend: osmesa
  shadows: true
  shadow_size: 2048
  antialias: 4
perception:
  pipeline: "depth_clusters"
  fallback: "stereo_quad"
  calibration: ""
  calibration_error:
    focal_scale: 0
    principal_point_px: 0
    extrinsic_rotation_deg: 0
    extrinsic_translation: 0
    hand_eye_rotation_deg: 0
    hand_eye_translation: 0
    stereo_baseline: 0
  motion:
    length: 0.1
    frames: 4
  stereo_quad:
    rig: "stereo"
    blur_sigma: 1.6
    harris_block: 5
    harris_k: 0.04
    harris_quality: 0.005
    canny_low: 20
    canny_high: 50
    min_area_px: 900
    max_area_fraction: 0.2
    fill_ratio: 0.88
    corner_radius_px: 7
    min_corner_vertices: 3
    max_row_error_px: 2.5
    max_tilt_deg: 40
    min_side: 0.03
    max_side: 0.8
    max_nonplanarity: 0.006
    min_height: 0.015
    subpixel: true
    paint_labels: true
    guided_match: true
    min_zncc: 0.7
    corner_subsets: true
    neck_px: 5
    min_plane_zncc: 0.95
    max_plane_offset_px: 0.75
    depth_from_pixels: true
    join_across_tape: true
    max_tape_width: 0.07
    tape:
      extend: true
      width_min: 0.035
      width_max: 0.065
      sliver: 0.03
      texture: 0.5
      lighter: 3
      face_tolerance: 20
  mono_plane:
    camera: "top"
    top_height: 0
    roi_x_min: 0.2
    roi_x_max: 1
    roi_y_min: -0.6
    roi_y_max: 0.6
    roi_height: 0
    gaussian_sigma: 1
    channel: table_contrast
    binarization: otsu
    min_contrast: 28
    adaptive_block: 151
    adaptive_offset: 20
    shadow_weight: 0.35
    open_px: 3
    close_px: 5
    min_side: 0.03
    max_side: 0.45
    min_rectangularity: 0.8
    refine_top_face: true
    split_touching: true
    edge_search_px: 3
    underexposed_mean: 35
    overexposed_mean: 225
    saturated_fraction: 0.4
  motion_stereo:
    camera: "wrist"
    mode: motion_stereo
    target: round_object
    min_frames: 3
    min_baseline: 0.005
    pairs: all_pairs
    parallax: object_patch
    matcher: bm
    block_size: 15
    min_range: 0.05
    max_range: 1
    min_match_score: 0.5
    size: subpixel_edges
    known_size: 0
    min_area_px: 400
  qr:
    cameras: ["wrist"]
    label_size: 0.05
    quiet_zone_modules: 2
    payload_regex: ""
    min_module_px: 1.5
    edge_threshold: 50
    max_candidates: 40
    scale_ladder: 4
    finder_patterns: true
    finder_locate: true
    rectify: true
    unread_looks: 3
    min_structure: 0.8
    max_reprojection_px: 3
  depth_clusters:
    rig: "stereo"
    roi_x_min: 0.2
    roi_x_max: 1
    roi_y_min: -0.6
    roi_y_max: 0.6
    roi_margin: 0.05
    downscale: 1
    faces_downscale: 2
    max_height: 0.4
    sgbm_block: 5
    sgbm_p1: 8
    sgbm_p2: 48
    sgbm_uniqueness: 5
    sgbm_speckle_window: 60
    sgbm_speckle_range: 2
    sgbm_disp12_max_diff: 1
    min_texture: 1
    texture_radius: 2
    median: 5
    plane_threshold: 0.006
    plane_iterations: 150
    plane_max_tilt_deg: 8
    plane_max_offset: 0.03
    plane_min_fraction: 0.005
    max_below_fraction: 0.18
    min_height: 0.02
    edge_step: 0.01
    crease_deg: 15
    colour_edge: 40
    grow_tolerance: 0.006
    min_side: 0.035
    max_side: 0.23
    min_long_side: 0.055
    max_hidden_outline: 0.25
    min_fill: 0.8
    merge_fill: 0.9
    merge_gap: 0.06
    round_faces: true
    max_plane_rms: 0.006
    max_face_tilt_deg: 50
    edge_search: 0.02
    edge_search_inward: 0.03
    edge_quantile: 0.5
    edge_min_contrast: 3
    edge_face_grey: 20
    edge_face_colour: 20
    edge_face_texture: 25
    tape:
      extend: true
      width_min: 0.035
      width_max: 0.065
      sliver: 0.03
      texture: 0.5
      lighter: 3
      face_tolerance: 20
    min_mean_grey: 18
    max_saturated: 0.4
    min_valid_fraction: 0.2
episode:
  velocity_scale: 1
  acceleration_scale: 2
  time_profile: time_optimal
  tool_speed: 1.5
  tool_acceleration: 8
  approach_distance: 0.15
  clearance: 0.3
  transfer_radius: 0
  pile_fill: 0.35
  transfer_margin: 0.03
  label_distance: 0.25
  label_margin: 0.03
  second_view_tilt_deg: 43
  second_view_paper: 0.1
  scene_clearance: 0.01
  label_follow: 0.07
  split_merged_faces: true
  defer_unread_labels: false
  topple_narrow: true
  drop_height: 0.03
  seal_timeout: 0.4
  release_time: 0.2
  still_velocity: 0.1
  still_timeout: 1
  max_attempts_per_parcel: 2
  max_picks: 0
  time_budget: 600
  perception_latency: 0.2
  planning_latency: 0.02
  scan:
    frames: 0
    from: [0, 0, 0]
    to: [0, 0, 0]
    settle: 0.05
  keyframes: true
  video: false
  video_camera: ""
  video_fps: 10
expect: {}
