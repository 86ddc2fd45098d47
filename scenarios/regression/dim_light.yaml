# Dim light: a quarter of the default light; perception must still work or flag it.
name: dim_light
description: 8 parcels under dim light (key 0.15, fill 0.08, ambient 0.08)
seed: 8
parcels:
  count: 8
  drop: {height: [0.01, 0.05], tilt_max_deg: 5}
lighting:
  lights:
    - {position: [1, 0.6, 2.2], target: [0.52, 0, 0], intensity: 0.15}
    - {position: [0.1, -0.7, 1.8], target: [0.52, 0, 0], intensity: 0.08, cast_shadow: false}
  ambient: 0.08
expect:
  min_sorted: 7  # 8 today
  max_centre_error_mm: 8  # 4.6 today (19.7 before the texture threshold followed the light)
  max_mis_sorted: 0
