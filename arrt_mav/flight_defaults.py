"""The flight defaults `arrt-mav plan` and the daemon share, in one place (importable without the planners).

A `.plan` written by the CLI and a mission uploaded by the daemon are compiled with the same
numbers unless a user changes them (`plan --vehicle-radius ...`, the daemon's settings file).
"""

VEHICLE_RADIUS_M = 0.3
"""Half a small quadcopter's span with propellers."""
POSITION_UNCERTAINTY_M = 1.0
"""GNSS and tracking error off the commanded line (a GNSS multicopter without RTK)."""
ACCEPTANCE_RADIUS_M = 1.0
"""NAV_WAYPOINT param2 and the corner model's R (PX4's NAV_ACC_RAD is 10 m when param2 is 0)."""
MIN_ACCEPTANCE_RADIUS_M = 0.2
"""The smallest radius a tight corner is given before the mission is refused."""
PLANNING_MARGIN_M = 0.1
"""Extra clearance while planning (not while checking), so the items' 1e-7 degree rounding
(~1 cm) cannot move a leg that runs along an inflated box's face into it."""
ROVER_HEIGHT_M = 1.0
"""A rover drives in the slab this high above the floor: a box reaching into it blocks the way."""
