# hard-window-4-clear (arrt_mav/maps/hard.py, seed 0): 4 boxes.
boxes:
  - {name: wall-south, min: [30, 0, 0], max: [31, 28, 30]}
  - {name: wall-north, min: [30, 32, 0], max: [31, 60, 30]}
  - {name: below-window, min: [30, 28, 0], max: [31, 32, 13]}
  - {name: above-window, min: [30, 28, 17], max: [31, 32, 30]}
