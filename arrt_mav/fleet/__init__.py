"""Fleet missions: several vehicles of one mission deconflicted in space and time.

One module a job:
  timing.py            speed model, timing tubes and time-parameterised routes (TimedRoute)
  segments.py          a fleet's routes as a flat table of linear motions, cut into short pieces
  closest_approach.py  exact closest approach of two linear motions whose clocks may disagree
  broad_phase.py       space and time bins over the pieces, so only nearby pairs reach the exact test
  conflicts.py         every pair of vehicles closer than the separation; the mission's minimum separation
  resolve.py           prioritised planning: orders, delays and holds, then re-planning around the others
  mission_items.py     the standard mission items that fly a schedule (speeds, loiters; launch times)
  intents.py           ASTM F3548-21 operational intents (4D volumes) and the check that none intersect
  simulate.py          flying the exported items: acceleration, corner speeds, speed error, holds
  scenarios.py         seeded crowded scenarios (corridor, circle, city, mixed speeds)
  distributed.py       the per-vehicle planning stage on a Dask cluster
  config.py, mission_fleet.py, plan_command.py   mission keys, `plan` with several vehicles, its options

The uncertainty model everywhere: a vehicle reaches each point of its route within a timing tube
around its schedule (earlier by its speed error, later by its speed error and its braking at
every leg; timing.py), plus `time_margin_s` either way for its launch, so two vehicles conflict
when points of their routes whose tubes overlap in time come closer than `separation_m`. A
vehicle stands at its first point before its first time and at its last point after its last time
(on the ground it still counts).
"""
