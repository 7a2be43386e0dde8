# arrt-mav serve settings (keys are arrt_mav.mavlink.daemon_config.DaemonConfig fields).
# Installed as /etc/arrt-mav/arrt-mav.yaml; the command line (--autopilot, --gcs, --map,
# --planner, --system-id, --log-format, --signing-key, --allow-gcs) overrides what is set here.
# Every setting is checked at start: a bad one exits 2 naming it, an unknown key too.

# Links, in MAVSDK's URL form (udpin, udpout, tcpin, tcpout, serial). The autopilot usually
# sends first (udpin), or is on a serial port (Raspberry Pi: serial:///dev/serial0:921600):
#   autopilot_url: serial:///dev/ttyACM0:921600
autopilot_url: udpin://127.0.0.1:14540
# UDP autopilot link: frames are taken from one sender address only. null: the first address
# that sends the autopilot's heartbeat; set it (HOST:PORT) when the autopilot or mavlink-router
# sends from a fixed port, e.g. 127.0.0.1:14580 for PX4 SITL.
autopilot_peer: null
# The GCS link: the GCS sends to this port and sees the daemon (1, 195) and, routed through it,
# the autopilot. Vehicle state is taken only from the autopilot link, requests only from this
# one. null: no GCS link; requests come over the autopilot link (mavlink-router serving the GCS).
gcs_url: udpin://127.0.0.1:14550
# MAVLink 2 signing on the GCS link: a file with the 32-byte key as 64 hex characters, mode 0600
# (e.g. `openssl rand -hex 32 > key && chmod 600 key`; the GCS needs the same key). Unsigned,
# wrongly signed and replayed frames are dropped.
signing_key_path: null
# GCS system ids whose requests are served (others get DENIED / SENDER_NOT_ALLOWED and are not
# routed to the autopilot); null: any but the vehicle's own.
allowed_gcs_system_ids: null

# The map: bounds, obstacles and the geodetic origin (the vehicle's home need not be at its altitude:
# see home_alt_tolerance_m below). SIGHUP reloads it. A shipped map as one file:
#   arrt-mav maps --export paper-small /etc/arrt-mav/map.yaml
map_path: /etc/arrt-mav/map.yaml

system_id: 1              # the vehicle's MAVLink system id; the daemon is component_id of it
component_id: 195          # MAV_COMP_ID_PATHPLANNER; 191 (MAV_COMP_ID_ONBOARD_COMPUTER) as the first release
autopilot: auto           # auto (from the heartbeat) | px4 | ardupilot (seq 0 = home)

# Planning
planner: null             # null: the map file's planner.algorithm (adapted-rrt-exgwo)
population: null          # null: the map file's planner settings
iterations: null
stations: null
planner_time_limit_s: null # the planner's deadline per leg; null: 0.8 x plan_timeout_s (it returns its best path then)
seed: 0
plan_timeout_s: 60        # a leg taking longer fails the request (INTERNAL_ERROR)
planning_margin_m: 0.1    # extra clearance while planning (lat/lon rounding cannot graze a box)
worker: process           # process | thread

# Mission items
end_action: land          # land | loiter | rtl | none
takeoff_alt_m: null       # climb above the start when on the ground; null: 5 m, or the map's height on a lower map
acceptance_radius_m: 1.0  # NAV_WAYPOINT param2 (PX4); on ArduPilot corners use max(this, 2 m = WPNAV_RADIUS default)

# The airframe: every flown leg and corner cut keeps radius + uncertainty beyond the map's clearance
vehicle_radius_m: 0.3        # half the span with propellers
position_uncertainty_m: 1.0  # GNSS + tracking error off the commanded line
min_acceptance_radius_m: 0.2 # the smallest radius a tight corner may be given (PX4 param2; ArduPilot: a stop)

# Home: landed, the surface under the vehicle nearest its GPS height is home's height in the map
home_alt_tolerance_m: 10.0   # farther than this from any surface: refused (START_INVALID)
max_home_offset_m: 1000.0    # home farther than this above or below the origin: refused

# A mission being flown (PX4 AUTO.MISSION, ArduPilot AUTO) is replaced only:
replace_in_flight: on_request  # on_request (param2 = 1) | never | always (also sparse missions)
# A mission a GCS uploads to the autopilot (QGroundControl's "Upload"): read back, planned between its
# waypoints and replaced by the checked mission; one that cannot be made safe is cleared and refused.
plan_uploaded_missions: false

# Upload to the autopilot
upload_deadline_s: 30     # everything: all attempts, uploads and read-backs
upload_attempts: 5        # inside upload_deadline_s; a lossy link stalls whole transfers
on_failure: restore       # after a failed upload or verify: restore the previous mission | clear
max_items: 500            # the vehicle's mission capacity

# Protocol
progress_interval_s: 1.0  # COMMAND_ACK IN_PROGRESS at least this often
link_timeout_s: 3.0       # no autopilot heartbeat this long = link down
max_sparse_items: 64      # sparse missions a GCS uploads to the daemon's component
replay_window_s: 60       # a finished request sent again this soon gets its final replayed, not re-run

# Operation
state_dir: null           # null: $STATE_DIRECTORY (systemd StateDirectory=, /var/lib/arrt-mav)
log_format: json          # json (journald) | text
log_level: info           # debug | info | warning | error
