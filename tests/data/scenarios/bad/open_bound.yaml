cameras:
  - name: top
    fovy: 160
