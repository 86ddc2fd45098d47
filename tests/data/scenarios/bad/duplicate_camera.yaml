# plain duplicates and clashes with the names a stereo pair makes
cameras:
  - name: top
  - name: top
  - name: cam
    kind: stereo
  - name: cam_left
  - name: side_right
  - name: side
    kind: stereo
