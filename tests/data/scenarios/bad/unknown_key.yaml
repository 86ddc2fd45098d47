# a misspelt key in the third camera
cameras:
  - name: left
  - name: right
  - name: top
    kind: fixed
    fovy_deg: 50
