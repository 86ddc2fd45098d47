# bin 3's default label "BIN:3" clashes with bin 1's explicit one
cell:
  bins:
    - id: 1
      label: "BIN:3"
    - id: 2
    - id: 2
    - id: 3
