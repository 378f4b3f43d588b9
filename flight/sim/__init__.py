"""The simulated PX4 quadrotor: what ``outcrop fly`` flies when there is no PX4.

It stands beside the flight runtime, not on it: it may import ``outcrop.flight.vehicle``
(the shared value types) and ``outcrop.flight.ned``, and the layers below the flight side
(perception, mapping, planning); no other runtime module, and the runtime never imports it.

Modules: ``dynamics`` (point-mass quadrotor with PX4-like position control and gusts),
``vehicle`` (the simulated PX4: modes, commands, offboard rules, failsafes, crash on
contact), ``telemetry`` (its MAVLink 2 telemetry and command decoding on UDP loopback),
``lockstep`` (the simulator in process, stepped in simulated time, as a runtime
``Vehicle`` and ``Clock``).
"""
