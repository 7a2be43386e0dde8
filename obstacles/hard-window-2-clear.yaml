# hard-window-2-clear (arrt_mav/maps/hard.py, seed 0): 4 boxes.
boxes:
  - {name: wall-south, min: [30, 0, 0], max: [31, 29, 30]}
  - {name: wall-north, min: [30, 31, 0], max: [31, 60, 30]}
  - {name: below-window, min: [30, 29, 0], max: [31, 31, 14]}
  - {name: above-window, min: [30, 29, 16], max: [31, 31, 30]}
