# hard-window-1-clear (arrt_mav/maps/hard.py, seed 0): 4 boxes.
boxes:
  - {name: wall-south, min: [30, 0, 0], max: [31, 29.5, 30]}
  - {name: wall-north, min: [30, 30.5, 0], max: [31, 60, 30]}
  - {name: below-window, min: [30, 29.5, 0], max: [31, 30.5, 14.5]}
  - {name: above-window, min: [30, 29.5, 15.5], max: [31, 30.5, 30]}
