# Two rooms joined by one corridor 6 m wide and 8 m high; a vehicle in each room flies to the
# other room, so they meet head-on in the corridor unless one waits (or finds another way).
name: corridor-headon
origin: {lat: 47.3977419, lon: 8.5455938, alt: 488.0}
bounds: {min: [0, 0, 0], max: [120, 40, 8]}
obstacles:
  - {name: wall-south, min: [40, 0, 0], max: [80, 17, 8]}
  - {name: wall-north, min: [40, 23, 0], max: [80, 40, 8]}
separation_m: 5.0
time_margin_s: 2.0
vehicles:
  - {id: west, start: [10, 20, 0], goal: [110, 32, 0]}
  - {id: east, start: [110, 8, 0], goal: [10, 32, 0]}
planner: {algorithm: adapted-rrt-exgwo, population: 25, iterations: 40, stations: 3, clearance_m: 0.5}
