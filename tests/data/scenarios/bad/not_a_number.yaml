cameras:
  - name: top
    fovy: abc
