parcels:
  size:
    x: [0.3, 0.2]
