"""The simulated PX4 quadrotor: what ``outcrop fly`` flies when there is no PX4.

It stands beside the flight runtime, not on it: it may import ``outcrop.flight.vehicle``
(the shared value types), ``outcrop.flight.ned`` and ``outcrop.flight.depth_sensor`` (the
scene renderer its sensor emulators use), and the layers below the flight side
(perception, mapping, planning); no other runtime module, and the runtime never imports it.

Modules: ``dynamics`` (point-mass quadrotor with PX4-like position control and gusts),
``vehicle`` (the simulated PX4: modes, commands, offboard rules, failsafes, crash on
contact), ``telemetry`` (its MAVLink 2 telemetry and command decoding on UDP loopback),
``lockstep`` (the simulator in process, stepped in simulated time, as a runtime
``Vehicle`` and ``Clock``), ``evo_emulator`` (TeraRanger Evo 64px and Evo 60 m emulators on
real pseudo-terminals, rendering the scene at the vehicle's true pose, on the machinery of
``serial_emulator`` and ``pty_port``).
"""
