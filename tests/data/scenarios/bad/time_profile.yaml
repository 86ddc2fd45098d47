episode:
  velocity_scale: 0.5
  time_profile: fastest
