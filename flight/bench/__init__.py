"""The benchmarks of ``outcrop bench``: planners, mapping, flights.

May import the flight runtime, the simulator and the layers below; never the command line
(``outcrop.flight.cli``), which imports it.

Modules: ``planners`` (every planner on the scenario families), ``mapping`` with
``mapping_cases`` / ``surface_accuracy`` / ``mapping_report`` / ``fusion_timing`` with its
frames in ``fusion_frames`` (OctoMap fusion speed and accuracy), ``flights`` (closed-loop
flights with the map unknown at take-off), ``lockstep_flight`` (a mission flown against
the simulator in simulated time, which the flight benchmark, ``outcrop fly --lockstep`` and
the flight tests use).
"""
