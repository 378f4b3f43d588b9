"""A second vehicle answering on the link is noticed before arming, and the flight refused
(``MavsdkSession.check_alone``): two simulators on one UDP port on loopback.

Two ``outcrop sim`` share system id 1, so their streams mix into one; what gives them away is
a position stream that contradicts itself (:class:`StreamCheck`).
"""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import pytest
from loopback import free_udp_port, wait_within
from pymavlink.dialects.v20 import common as mavlink

from outcrop.flight.mavsdk_session import ALONE_WINDOW_S, StreamCheck
from outcrop.flight.sim.state import SimVehicleConfig
from outcrop.flight.sim.vehicle import SimVehicle
from outcrop.flight.vehicle import LinkError

pytest.importorskip("mavsdk.asyncio")

from outcrop.flight.link import VehicleLink  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
OUTCROP = str(Path(sys.executable).with_name("outcrop"))
HOP = {
    "bounds": {"min": [-3, -6, 0], "max": [16, 6, 6]},
    "start": [0, 0, 2],
    "goal": [12, 0, 2],
    "vehicle": {"radius_m": 0.3},
    "obstacles": [{"type": "box", "center": [6, 0, 2], "size": [1, 3, 4]}],
}
TWO = ": stop one or give each its own port"


def _stream(check: StreamCheck, samples: list[tuple[float, float, float]]) -> str | None:
    """Feed (time [s], x [m], vx [m/s]) samples; the verdict."""
    for t, x, vx in samples:
        check.add(t, (x, 0.0, -2.0), (vx, 0.0, 0.0))
    return check.verdict()


def test_one_vehicles_stream_is_not_two() -> None:
    moving = [(0.1 * i, 0.2 * i, 2.0) for i in range(30)]  # 2 m/s, 0.2 m a sample
    assert _stream(StreamCheck(), moving) is None
    rebooted = [(t + (5.0 if t < 0.5 else -0.5), 0.0, 0.0) for t in (0.1 * i for i in range(10))]
    assert _stream(StreamCheck(), rebooted) is None  # its clock went back once
    resets = [(0.1 * i, 2.0 * (i >= 5) + 2.0 * (i >= 40), 0.0) for i in range(60)]
    assert _stream(StreamCheck(), resets) is None  # its estimate reset twice, 3.5 s apart


def test_two_clocks_or_two_places_in_one_stream_are_two_vehicles() -> None:
    clocks = [(t + offset, 0.0, 0.0) for t in (0.1, 0.2, 0.3) for offset in (0.0, 7.0)]
    assert _stream(StreamCheck(), clocks) == "its position stream's clock jumps back and forth"
    places = [(0.1 * i, 3.0 * (i % 2), 0.0) for i in range(6)]  # one clock, 3 m apart
    assert _stream(StreamCheck(), places) == "its position jumps back and forth by 3.0 m"


@contextmanager
def sims(port: int, *configs: dict[str, object]) -> Iterator[list[SimVehicle]]:
    """Simulated vehicles all sending to ``port`` on 127.0.0.1, started 0.5 s apart."""
    with ExitStack() as stack:
        vehicles = []
        for i, extra in enumerate(configs):
            config = SimVehicleConfig(gcs_port=port, **extra)  # type: ignore[arg-type]
            sim = stack.enter_context(SimVehicle(config))
            if i:
                time.sleep(0.5)
            sim.start(time_scale=1.0)
            vehicles.append(sim)
        yield vehicles


async def _arm(port: int) -> float:
    """Connect, wait for health and arm; how long the arm took [s]."""
    link = await wait_within(VehicleLink.connect(f"udpin://127.0.0.1:{port}", 10.0), 20.0)
    async with link:
        await wait_within(link.wait_healthy(10.0), 20.0)
        t0 = time.monotonic()
        await wait_within(link.arm(), 20.0)
        return time.monotonic() - t0


@pytest.mark.parametrize(
    ("second", "evidence"),
    [
        ({}, "its position stream's clock jumps back and forth"),  # booted 0.5 s later
        ({"system_id": 2}, "system ids 1, 2"),
    ],
)
def test_arming_is_refused_with_a_second_vehicle_on_the_link(
    second: dict[str, object], evidence: str
) -> None:
    port = free_udp_port()
    with sims(port, {}, second) as vehicles:
        with pytest.raises(LinkError) as refused:
            asyncio.run(_arm(port))
        assert not any(v.armed for v in vehicles)
    assert refused.value.result == "TWO_VEHICLES"
    url = f"udpin://127.0.0.1:{port}"
    assert str(refused.value) == f"two vehicles answer on {url} ({evidence}){TWO}"


def test_one_vehicle_arms_at_most_the_watch_window_after_connecting() -> None:
    port = free_udp_port()
    with sims(port, {}) as (vehicle,):
        took_s = asyncio.run(_arm(port))
        assert vehicle.armed
    assert took_s < ALONE_WINDOW_S + 0.3


def test_fly_connect_refuses_to_take_off_with_two_simulators_on_one_port(
    tmp_path: Path,
) -> None:
    scene = tmp_path / "hop.json"
    scene.write_text(json.dumps(HOP))
    port = free_udp_port()
    with sims(port, {}, {}) as vehicles:  # two ``outcrop sim SCENE --port N``, in process
        run = subprocess.run(
            [OUTCROP, "fly", "--connect", f"udpin://127.0.0.1:{port}", "--synthetic-depth",
             str(scene), "--out", str(tmp_path / "rec")],
            capture_output=True, text=True, timeout=120, check=False, cwd=REPO,
        )  # fmt: skip
        flying = (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_NAV_TAKEOFF)
        asked = [c for v in vehicles for _, c, _ in v.received_commands if c in flying]
        assert not asked and not any(v.armed for v in vehicles)
    assert run.returncode == 1
    summary = json.loads(run.stdout)
    reason = f"two vehicles answer on udpin://127.0.0.1:{port} (its position stream's clock"
    assert summary["status"] == "REFUSED" and summary["reason"].startswith(reason)
    assert summary["reason"].endswith(TWO)
    assert run.stderr.strip().splitlines()[-1] == f"outcrop fly: REFUSED: {summary['reason']}"
    assert json.loads((tmp_path / "rec" / "flight.json").read_text()) == summary
