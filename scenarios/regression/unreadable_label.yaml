# Unreadable labels: half the labels are damaged; those parcels go to the reject bin.
name: unreadable_label
description: 6 parcels, half with damaged labels, sorted to their bins or the reject bin
seed: 12
parcels:
  count: 6
  labels: {unreadable_fraction: 0.5}
  drop: {height: [0.01, 0.05], tilt_max_deg: 5}
expect:
  min_sorted: 5  # 6 today
  max_mis_sorted: 0
