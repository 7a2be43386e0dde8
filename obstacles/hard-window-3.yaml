# hard-window-3 (arrt_mav/maps/hard.py, seed 0): 4 boxes.
boxes:
  - {name: wall-south, min: [100, 0, 0], max: [101, 88.5, 40]}
  - {name: wall-north, min: [100, 91.5, 0], max: [101, 120, 40]}
  - {name: below-window, min: [100, 88.5, 0], max: [101, 91.5, 8.5]}
  - {name: above-window, min: [100, 88.5, 11.5], max: [101, 91.5, 40]}
