# hard-corridors (arrt_mav/maps/hard.py, seed 0): 7 boxes.
boxes:
  - {name: wall1, min: [0, 2, 0], max: [98.5, 2.2, 3]}
  - {name: wall2, min: [1.5, 4.2, 0], max: [100, 4.4, 3]}
  - {name: wall3, min: [0, 6.4, 0], max: [98.5, 6.6, 3]}
  - {name: wall4, min: [1.5, 8.6, 0], max: [100, 8.8, 3]}
  - {name: wall5, min: [0, 10.8, 0], max: [98.5, 11, 3]}
  - {name: wall6, min: [1.5, 13, 0], max: [100, 13.2, 3]}
  - {name: wall7, min: [0, 15.2, 0], max: [98.5, 15.4, 3]}
