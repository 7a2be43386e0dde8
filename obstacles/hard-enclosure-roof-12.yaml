# hard-enclosure-roof-12 (arrt_mav/maps/hard.py, seed 0): 8 boxes.
boxes:
  - {name: wall-west, min: [20, 20, 0], max: [20.5, 40, 12]}
  - {name: wall-south, min: [20.5, 20, 0], max: [39.5, 20.5, 12]}
  - {name: wall-north, min: [20.5, 39.5, 0], max: [39.5, 40, 12]}
  - {name: wall-east, min: [39.5, 20, 0], max: [40, 40, 12]}
  - {name: roof-west, min: [20, 20, 12], max: [24, 40, 12.5]}
  - {name: roof-east, min: [36, 20, 12], max: [40, 40, 12.5]}
  - {name: roof-south, min: [24, 20, 12], max: [36, 24, 12.5]}
  - {name: roof-north, min: [24, 36, 12], max: [36, 40, 12.5]}
