"""The flight runtime: what flies an aircraft, on the companion computer next to PX4.

May import ``outcrop.perception``, ``outcrop.mapping`` and ``outcrop.planning``; never its
subpackages ``sim``, ``cli`` or ``bench``.  This ``__init__`` imports nothing (importing the
simulator must not load the runtime).

Modules:

- the vehicle: ``vehicle`` (what the runner asks of a vehicle and what it reports: shared
  value types, the only runtime module the simulator may import besides ``ned``), ``ned``
  (ENU ↔ NED, the only place NED exists), ``link`` on ``mavsdk_session`` (the MAVSDK
  vehicle link, the only modules importing mavsdk);
- the mission: ``mission`` (mission files), ``depth_sensor`` (the on-board sensor rendering
  a scene), ``strategy`` (how a vehicle gets to a goal, as the runner sees it);
- the navigator: ``navigator`` (with ``navigator_config``), ``replanner`` (when to plan,
  and taking the plans), ``replan`` (one plan on a map snapshot: the clearance floor, goals
  too close to rock), ``plan_worker`` (the planning process beside the tick), ``live_map``
  (the map fused frame by frame), ``path_follower`` (the set point along the path) with
  ``path_track`` (path geometry), ``heading`` (which way it looks) and ``vertical_look``
  (a narrow sensor's look above and below an opening); ``sidestep`` (the thesis's reactive
  mode);
- the flight: ``supervisor`` (failsafes), ``runner`` (the sense → map → plan → act loop,
  with ``flight_config`` and ``arrival``: when it is at the goal), ``flight_result`` (its
  summary), ``recording`` (the flight's dataset directory).

Subpackages, which the runtime never imports:

- ``sim``: the simulated PX4 quadrotor (MAVLink on UDP loopback) and its lock-step vehicle,
  beside the runtime (of it, only ``vehicle`` and ``ned``);
- ``bench``: the benchmarks (``outcrop bench``), on the runtime and the simulator;
- ``cli``: the ``outcrop`` command line, on all of them.
"""
