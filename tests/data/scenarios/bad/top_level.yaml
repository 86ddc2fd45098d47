name: my scenario
seed: -1
seed: 2
robot:
  model: UR5e
  tool: suction
  home: [0, x]
