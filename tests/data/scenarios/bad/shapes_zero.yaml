parcels:
  shapes:
    box: 0
