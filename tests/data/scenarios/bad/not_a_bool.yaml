cell:
  bins:
    - id: 1
    - id: 2
      reject: yes
