name: broken
parcels:
  count: 3
  size: [0.1, 0.2
cameras: []
