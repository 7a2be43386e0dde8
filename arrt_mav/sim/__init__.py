"""The simulated vehicle: a SITL-free mock PX4 / ArduPilot autopilot on UDP loopback.

Nothing in the companion daemon or its clients imports this package: tests, benchmarks, the
demo and ``arrt-mav mock-vehicle`` do. It sits above :mod:`arrt_mav.mavlink` and reuses its
sans-IO mission protocol, as a real autopilot's MAVLink module sits beside its storage.

One module a job:
  vehicle.py        MockVehicle: the socket loop, message dispatch, commands, flight glue
  config.py         MockVehicleConfig (flavour, home, ids, rates, storage model), home parsing
  endpoint.py       udpout:// / udpin:// loopback URLs, free UDP ports
  firmware.py       each firmware's identity and the status messages it sends (pure builders)
  parameters.py     the parameter protocol (PARAM_*), PX4's and ArduPilot's int encodings
  storage.py        what PX4 and ArduPilot Copter keep of a mission item and report back
  flight_model.py   armed state, flight modes, flying a mission, a mission replaced in flight
  faults.py         seeded drop / duplicate / delay of packets, forced mission results
  run.py            `arrt-mav mock-vehicle`: one vehicle until SIGINT / SIGTERM
  demo.py           `make demo`: mock vehicle + daemon + GCS, one request end to end
"""
