"""Fleet missions: several vehicles of one mission deconflicted in space and time.

One module a job:
  timing.py            speed model and time-parameterised routes (TimedRoute)
  segments.py          a fleet's routes as a flat table of linear motions, cut into short pieces
  closest_approach.py  exact closest approach of two linear motions under a timing margin
  broad_phase.py       space and time bins over the pieces, so only nearby pairs reach the exact test
  conflicts.py         every pair of vehicles closer than the separation; the mission's minimum separation
  resolve.py           prioritised planning: delays and holds first, then re-planning around the others
  intents.py           operational intents (4D volumes per vehicle) and the check that none intersect

The uncertainty model everywhere: a vehicle may run up to `time_margin_s` early or late on its
schedule, so two vehicles conflict when points of their routes timed at most 2 x time_margin_s
apart come closer than `separation_m`. A vehicle stands at its first point before its first time
and at its last point after its last time (on the ground it still counts).
"""
