cameras:
  name: top
