# hard-window-3 (arrt_mav/maps/hard.py, seed 0): 4 boxes.
boxes:
  - {name: wall-south, min: [30, 0, 0], max: [31, 28.5, 30]}
  - {name: wall-north, min: [30, 31.5, 0], max: [31, 60, 30]}
  - {name: below-window, min: [30, 28.5, 0], max: [31, 31.5, 13.5]}
  - {name: above-window, min: [30, 28.5, 16.5], max: [31, 31.5, 30]}
