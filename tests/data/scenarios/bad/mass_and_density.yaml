parcels:
  mass: [0.1, 2.0]
  density: [100, 200]
