parcels:
  settle:
    max_time: 2
    hold_time: 2.5
