# Dense clutter: 30 parcels dropped on a smaller area, so that they stack and touch; the 3-D
# baseline separates touching and stacked parcels.
name: dense_clutter
description: 30 parcels in dense clutter with stacks, depth_clusters with stereo_quad fallback
seed: 7
parcels:
  count: 30
  drop: {region: {x: [0.40, 0.80], y: [-0.30, 0.30]}, height: [0.02, 0.30]}
expect:
  min_sorted: 21  # 22 today (27 at a8c6af1; over seeds 1-5 the mean rose 21.4 -> 22.2)
  max_mis_sorted: 4  # 2 today: labels face up when picked that the label view did not read
  # 4 today: 3 pushed out of the reject bin's pile (about 10 of the 30 parcels go there) and 1
  # knocked off the table; over seeds 1-5 both builds drop 3-4 per episode (19 and 17 in all)
  max_dropped: 4
