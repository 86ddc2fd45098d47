# parcels need a bin that is not the reject bin
parcels:
  count: 4
cell:
  bins:
    - id: 9
      reject: true
