perception:
  depth_clusters:
    tape: {width_min: 0.07, width_max: 0.05}
