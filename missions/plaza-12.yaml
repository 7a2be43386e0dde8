# A plaza: 12 vehicles on a circle of 40 m, each flying to the far side of the centre (its goal
# sits 15 degrees past the opposite start, so no goal lands on another's start). Every route
# crosses the centre: flown together they must be deconflicted.
name: plaza-12
origin: {lat: 47.3977419, lon: 8.5455938, alt: 488.0}
bounds: {min: [0, 0, 0], max: [100, 100, 30]}
obstacles:
  - {name: fountain, min: [47, 47, 0], max: [53, 53, 3]}
separation_m: 5.0
time_margin_s: 2.0
vehicles:
  - {id: p00, start: [90.0, 50.0, 0], goal: [11.36, 39.65, 0]}
  - {id: p01, start: [84.64, 70.0, 0], goal: [21.72, 21.72, 0]}
  - {id: p02, start: [70.0, 84.64, 0], goal: [39.65, 11.36, 0]}
  - {id: p03, start: [50.0, 90.0, 0], goal: [60.35, 11.36, 0]}
  - {id: p04, start: [30.0, 84.64, 0], goal: [78.28, 21.72, 0]}
  - {id: p05, start: [15.36, 70.0, 0], goal: [88.64, 39.65, 0]}
  - {id: p06, start: [10.0, 50.0, 0], goal: [88.64, 60.35, 0]}
  - {id: p07, start: [15.36, 30.0, 0], goal: [78.28, 78.28, 0]}
  - {id: p08, start: [30.0, 15.36, 0], goal: [60.35, 88.64, 0]}
  - {id: p09, start: [50.0, 10.0, 0], goal: [39.65, 88.64, 0]}
  - {id: p10, start: [70.0, 15.36, 0], goal: [21.72, 78.28, 0]}
  - {id: p11, start: [84.64, 30.0, 0], goal: [11.36, 60.35, 0]}
planner: {algorithm: adapted-rrt-exgwo, population: 25, iterations: 40, stations: 3, clearance_m: 0.5}
