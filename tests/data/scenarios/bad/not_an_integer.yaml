parcels:
  count: 2.5
