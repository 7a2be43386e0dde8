# hard-window-1 (arrt_mav/maps/hard.py, seed 0): 4 boxes.
boxes:
  - {name: wall-south, min: [100, 0, 0], max: [101, 89.5, 40]}
  - {name: wall-north, min: [100, 90.5, 0], max: [101, 120, 40]}
  - {name: below-window, min: [100, 89.5, 0], max: [101, 90.5, 9.5]}
  - {name: above-window, min: [100, 89.5, 10.5], max: [101, 90.5, 40]}
