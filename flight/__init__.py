"""Composition root: the ``outcrop`` command line and the flight side.

Modules:

- command line: ``cli`` (the entry point), ``fly_args`` / ``fly_command`` (``outcrop fly``),
  ``sim_command`` (``outcrop sim``), ``plan_command``, ``replay``, ``bench_mapping`` (with
  ``bench_mapping_cases`` / ``bench_mapping_report``), ``bench_flight``;
- the vehicle: ``ned`` (ENU ↔ NED, the only place NED exists), ``link`` (the MAVSDK vehicle
  link, the only module importing mavsdk), ``sim_dynamics`` / ``sim_vehicle`` /
  ``sim_telemetry`` (a simulated PX4 quadrotor over MAVLink on UDP loopback), ``lockstep``
  (the simulator stepped in simulated time, in process);
- the mission: ``mission`` (mission files), ``depth_sensor`` (the on-board sensor rendering
  the scene), ``navigator`` (live map, replanning, set points), ``sidestep`` (the thesis's
  reactive mode), ``supervisor`` (failsafes), ``runner`` (the sense → map → plan → act
  loop), ``recording`` / ``flight_plots`` (the flight's dataset directory and pictures).
"""
