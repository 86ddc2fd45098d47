seed: 3
parcels: 5
