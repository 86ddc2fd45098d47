# Dense clutter: 30 parcels dropped on a smaller area, so that they stack and touch; the 3-D
# baseline separates touching and stacked parcels.
name: dense_clutter
description: 30 parcels in dense clutter with stacks, depth_clusters with stereo_quad fallback
seed: 7
parcels:
  count: 30
  drop: {region: {x: [0.40, 0.80], y: [-0.30, 0.30]}, height: [0.02, 0.30]}
expect:
  min_sorted: 21  # 24 today (21 before the depth_clusters precision work)
  max_mis_sorted: 4  # 3 today: labels face up when picked that the label view did not read
  max_dropped: 2  # 2 today: both lost from the cup in a transfer
