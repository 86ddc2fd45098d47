cameras:
  - name: top
    width: 5000
    height: 720
