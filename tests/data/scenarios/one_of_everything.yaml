# Every option of the scenario schema used at least once, each at a non-default value
# (cylinders, mass instead of density, no labels, mixed palette, jaw tool, every camera kind,
# look_at and rpy together, a directional light, ...). scenario_test round-trips it.
name: one_of_everything-v1.2
description: "every option once: \"quoted\", back\\slash,\ttab, ünïcode"
seed: 18446744073709551615
cell:
  table:
    size: [1.0, 1.6]
    center: [0.55, -0.05]
    top_z: -0.02
    height: 0.8
  bins:
    - id: 0
      label: "zero bin"
      position: [0.1, 0.6, -0.02]
      size: [0.35, 0.3, 0.15]
    - id: 7
      position: [-0.3, -0.5, -0.02]
    - id: 999
      label: "REJECT"
      position: [-0.45, 0.0, -0.02]
      size: [0.2, 0.2, 0.1]
      reject: true
parcels:
  count: 5
  size:
    x: [0.05, 0.05]
    y: [0.06, 0.09]
    z: [0.03, 0.2]
  mass: [0.2, 1.5]
  shapes:
    box: 0.5
    cylinder: 2
  labels:
    mode: none
    payload: "{id}->{bin}"
    size: 0.03
    unreadable_fraction: 0.25
  appearance:
    palette: mixed
    texture: false
    tape: false
  drop:
    region:
      x: [0.45, 0.75]
      y: [-0.2, 0.25]
    height: [0.0, 0.1]
    tilt_max_deg: 45
    min_gap: 0.01
  settle:
    max_time: 3.5
    linear_tol: 0.01
    angular_tol: 0.1
    hold_time: 0.5
    cache: false
robot:
  model: so101
  base:
    position: [0.0, 0.0, 0.01]
    rpy: [0, 0, 1.5707963267948966]
  tool: jaw
  suction:
    cup_diameter: 0.02
    vacuum_kpa: 80
  home: [0, -1.2, 1.5, 0.3, -1e-3]
cameras:
  - name: pair
    kind: stereo
    pose:
      position: [0.65, 0.1, 1.0]
      rpy: [3.14159, 0, 0]   # ignored: look_at wins
      look_at: [0.6, 0.0, 0.0]
      up: [1, 0, 0]
    width: 640
    height: 480
    fovy: 50.5
    baseline: 0.065
    noise_sigma: 2.5
    distortion:
      k1: -0.12
      k2: 0.03
  - name: overhead
    kind: fixed
    pose:
      position: [0.6, 0.0, 1.3]
      rpy: [3.141592653589793, 0, 1.5707963267948966]
    width: 4096
    height: 16
    fovy: 30
  - name: hand
    kind: wrist
    parent: gripper_link
    pose:
      position: [0.0, -0.05, 0.03]
      look_at: [0.0, -0.05, 0.5]
      up: [0, -1, 0]
    fovy: 75
lighting:
  lights:
    - position: [0.5, 0.5, 3.0]
      target: [0.6, 0.0, 0.0]
      directional: true
      intensity: 1
      cast_shadow: false
  ambient: 0.4
  randomize:
    intensity: 0.2
    position: 0.05
render:
  backend: auto
  shadows: false
  shadow_size: 256
  antialias: 0
perception:
  pipeline: mono_plane
  fallback: depth_clusters
  calibration: "calibration.yaml"
  calibration_error: {focal_scale: 0.002, principal_point_px: 1.5, extrinsic_rotation_deg: 0.1,
                      extrinsic_translation: 0.001, hand_eye_rotation_deg: 0.1,
                      hand_eye_translation: 0.001, stereo_baseline: 0.0005}
  motion: {length: 0.08, frames: 5}
  stereo_quad: {subpixel: false, paint_labels: false, min_corner_vertices: 4, guided_match: false,
                min_zncc: 0.8, corner_subsets: false, neck_px: 3, min_plane_zncc: 0.9, max_plane_offset_px: 1.5,
                depth_from_pixels: false,
                join_across_tape: false, max_tape_width: 0.05,
                tape: {extend: false, width_min: 0.03, width_max: 0.06}}
  mono_plane: {binarization: adaptive, channel: gray, refine_top_face: false, split_touching: false,
               top_height: 0.06, roi_height: 0.02}
  motion_stereo: {matcher: sgbm, mode: monocular, pairs: consecutive, parallax: dense_median,
                  size: enclosing_circle, known_size: 0.06, target: parcels}
  qr: {cameras: [top, wrist], payload_regex: "BIN:[0-9]+;ID:P[0-9]+", scale_ladder: 2, finder_patterns: false, finder_locate: false, rectify: false, unread_looks: 1}
  depth_clusters: {downscale: 2, faces_downscale: 1, median: 3, round_faces: false,
                   tape: {extend: false, sliver: 0.02, texture: 0.4, lighter: 5, face_tolerance: 25}}
episode: {velocity_scale: 0.5, acceleration_scale: 1.5, time_profile: cycloidal, tool_speed: 0.8, tool_acceleration: 3,
          approach_distance: 0.12, clearance: 0.35, transfer_radius: 0.4, label_distance: 0.2, label_margin: 0.05, second_view_tilt_deg: 40, second_view_paper: 0.2, scene_clearance: 0.02, label_follow: 0.06, split_merged_faces: false, defer_unread_labels: true, topple_narrow: false,
          drop_height: 0.05, seal_timeout: 0.5,
          release_time: 0.3, still_velocity: 0.05, still_timeout: 2, max_attempts_per_parcel: 3, max_picks: 30, time_budget: 300,
          perception_latency: 0.3, planning_latency: 0.05,
          scan: {frames: 3, from: [0.5, -0.05, 0.4], to: [0.5, 0.05, 0.4], settle: 0.1},
          keyframes: false, video: true,
          video_camera: overhead, video_fps: 5}
expect: {min_sorted_fraction: 0.9, max_mis_sorted: 0, max_dropped: 1, max_left: 2, min_sorted: 5,
         min_first_try_rate: 0.8, max_mean_cycle_s: 6, max_centre_error_mm: 5, max_wall_s: 120,
         stop_reason: table_clear}
