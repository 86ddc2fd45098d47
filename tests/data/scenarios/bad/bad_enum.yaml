cameras:
  - name: top
    kind: mono
