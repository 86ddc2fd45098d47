# several unrelated problems: all reported, in document order
rendr:
  antialias: 2
lighting:
  ambient: 1.5
  lights:
    - intensity: -0.1
    - position: [1, 1, 2]
      target: [1, 1, 2]
cell:
  table:
    size: [0.05, 1.2]
    height: tall
