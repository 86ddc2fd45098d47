# Heavy parcels: 2-4 kg on a 50 mm cup at 80 kPa (157 N); gentler accelerations keep the seal
# (5 kg on the default 40 mm cup at 60 kPa, 75 N, lost its seal on every lift).
name: heavy_parcels
description: 6 parcels of 2-4 kg; a larger cup; slower accelerations
seed: 4
parcels:
  count: 6
  mass: [2.0, 4.0]
  drop: {height: [0.01, 0.05], tilt_max_deg: 5}
robot:
  suction: {cup_diameter: 0.05, vacuum_kpa: 80}
episode: {acceleration_scale: 1.0, tool_acceleration: 3}
expect:
  min_sorted: 5  # 6 today
  max_mis_sorted: 0
  max_dropped: 1
  # 6 of 6 held at the first grasp, 4.6 s per parcel; before the seal rode out its own
  # 10-40 ms transient (sim/suction.cc), half broke before the lift and the mean was 9.6 s
  min_first_try_rate: 0.8
  max_mean_cycle_s: 6
