cameras:
  - name: top
    kind: fixed
    baseline: 0.1
  - name: pair
    kind: stereo
    parent: wrist_3_link
