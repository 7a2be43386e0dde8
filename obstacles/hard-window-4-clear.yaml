# hard-window-4-clear (arrt_mav/maps/hard.py, seed 0): 4 boxes.
boxes:
  - {name: wall-south, min: [100, 0, 0], max: [101, 88, 40]}
  - {name: wall-north, min: [100, 92, 0], max: [101, 120, 40]}
  - {name: below-window, min: [100, 88, 0], max: [101, 92, 8]}
  - {name: above-window, min: [100, 88, 12], max: [101, 92, 40]}
