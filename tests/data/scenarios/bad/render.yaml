render:
  shadow_size: 3000
  antialias: 3
  backend: vulkan
