# hard-window-2-clear (arrt_mav/maps/hard.py, seed 0): 4 boxes.
boxes:
  - {name: wall-south, min: [100, 0, 0], max: [101, 89, 40]}
  - {name: wall-north, min: [100, 91, 0], max: [101, 120, 40]}
  - {name: below-window, min: [100, 89, 0], max: [101, 91, 9]}
  - {name: above-window, min: [100, 89, 11], max: [101, 91, 40]}
