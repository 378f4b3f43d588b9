"""The flight runtime: what flies an aircraft, on the companion computer next to PX4.

May import ``outcrop.perception``, ``outcrop.mapping`` and ``outcrop.planning``; never its
subpackages ``sim``, ``cli`` or ``bench``.  This ``__init__`` imports nothing (importing the
simulator must not load the runtime).

Modules:

- the vehicle: ``vehicle`` (what the runner asks of a vehicle and what it reports: shared
  value types, the only runtime modules the simulator may import besides ``ned``), ``ned``
  (ENU ↔ NED, the only place NED exists), ``link`` (the MAVSDK vehicle link, the only
  module importing mavsdk);
- the mission: ``mission`` (mission files), ``depth_sensor`` (the on-board sensor rendering
  a scene), ``strategy`` (how a vehicle gets to a goal, as the runner sees it),
  ``navigator`` (live map, replanning, set points) with ``path_track`` and
  ``vertical_look``, ``sidestep`` (the thesis's reactive mode), ``supervisor`` (failsafes),
  ``runner`` (the sense → map → plan → act loop), ``recording`` (the flight's dataset
  directory).

Subpackages, each importing the runtime but not the other way round:

- ``sim``: the simulated PX4 quadrotor (MAVLink on UDP loopback) and its lock-step vehicle;
- ``bench``: the benchmarks (``outcrop bench``);
- ``cli``: the ``outcrop`` command line.
"""
