# numbers are plain scalars; a quoted "45" is a string
cameras:
  - name: top
    fovy: "45"
