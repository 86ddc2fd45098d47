# The third paper's setting: one layer of parcels of a known, equal height (60 mm) lying apart on
# the table, a fixed top camera, mono_plane back-projecting onto the plane at that height.
name: "single_layer"
description: "8 upright parcels of one height in a single layer; top camera; mono_plane"
seed: 1
parcels:
  count: 8
  size: {x: [0.10, 0.18], y: [0.07, 0.12], z: [0.06, 0.06]}
  drop:
    region: {x: [0.30, 0.76], y: [-0.36, 0.36]}
    height: [0.0, 0.005]
    tilt_max_deg: 0
perception:
  pipeline: mono_plane
  mono_plane: {top_height: 0.06}
