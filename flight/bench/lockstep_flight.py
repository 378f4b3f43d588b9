"""A mission flown against the simulated PX4 stepped in simulated time, in process.

The flight runtime (:func:`outcrop.flight.runner.fly_mission`) on the simulator's
:class:`outcrop.flight.sim.lockstep.LockstepVehicle`, which is its vehicle and its clock:
fast, deterministic flights.  What ``outcrop bench flight``, ``outcrop fly --lockstep`` and
most flight tests fly.
"""

from __future__ import annotations

from typing import Any

from outcrop.flight.flight_config import FlightConfig
from outcrop.flight.flight_result import FlightResult
from outcrop.flight.mission import Mission
from outcrop.flight.recording import FlightRecorder
from outcrop.flight.runner import Interrupt, Progress, fly_mission
from outcrop.flight.sim.lockstep import (
    LockstepVehicle,
    scene_clearance,
    sim_config_for,
    sim_crash_probe,
)
from outcrop.flight.sim.vehicle import SimVehicle
from outcrop.flight.strategy import Strategy
from outcrop.flight.vehicle import DepthSource
from outcrop.planning.scene import Scene

__all__ = ["fly_scene_lockstep"]


async def fly_scene_lockstep(
    scene: Scene,
    depth: DepthSource,
    navigator: Strategy,
    mission: Mission,
    config: FlightConfig | None = None,
    *,
    recorder: FlightRecorder | None = None,
    progress: Progress | None = None,
    interrupt: Interrupt | None = None,
    **sim_kw: Any,
) -> tuple[FlightResult, SimVehicle]:
    """Fly ``mission`` in ``scene`` with the simulator stepped in simulated time.

    ``sim_kw`` go to :class:`SimVehicleConfig` (dynamics, battery ...).  Returns the result
    and the simulator (its final state, crash record and failsafes).
    """
    sim = SimVehicle(sim_config_for(scene, False, **sim_kw), scene.geometry.signed_distance)
    vehicle = LockstepVehicle(sim)
    result = await fly_mission(
        vehicle, vehicle, depth, navigator, mission, config, recorder=recorder,
        clearance_probe=scene_clearance(scene), crash_probe=sim_crash_probe(sim),
        progress=progress, interrupt=interrupt,
    )  # fmt: skip
    return result, sim
