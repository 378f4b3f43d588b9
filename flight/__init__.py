"""Composition root: the ``outcrop`` command line and the flight side.

Modules: ``cli`` (the entry point), ``plan_command`` (``outcrop plan``), ``replay``
(``outcrop replay``), ``bench_mapping`` (``outcrop bench mapping``), ``ned`` (ENU ↔ NED,
the only place NED exists), ``link`` (the MAVSDK vehicle link, the only module importing
mavsdk), ``sim_dynamics`` / ``sim_vehicle`` (a simulated PX4 quadrotor over MAVLink on UDP
loopback).  The mission runner, the supervisor and ``outcrop fly`` are not built yet.
"""
