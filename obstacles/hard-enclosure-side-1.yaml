# hard-enclosure-side-1 (arrt_mav/maps/hard.py, seed 0): 8 boxes.
boxes:
  - {name: wall-west, min: [20, 20, 0], max: [20.5, 40, 12]}
  - {name: wall-south, min: [20.5, 20, 0], max: [39.5, 20.5, 12]}
  - {name: wall-north, min: [20.5, 39.5, 0], max: [39.5, 40, 12]}
  - {name: roof, min: [20, 20, 12], max: [40, 40, 12.5]}
  - {name: east-south, min: [39.5, 20, 0], max: [40, 29.5, 12]}
  - {name: east-north, min: [39.5, 30.5, 0], max: [40, 40, 12]}
  - {name: east-below, min: [39.5, 29.5, 0], max: [40, 30.5, 2]}
  - {name: east-above, min: [39.5, 29.5, 3], max: [40, 30.5, 12]}
