"""Against real PX4 SITL (the SIH quadrotor): take-off and landing on PX4's terms, a flight
with synthetic depth.  Skipped unless ``OUTCROP_PX4_SITL`` names a PX4 SITL build folder
(the one holding ``bin/px4`` and ``etc/``)."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from loopback import wait_within

from outcrop.flight.px4_sitl import PX4_SITL_ENV, Px4Sitl, Px4SitlError, check_build

pytest.importorskip("mavsdk.asyncio")

from outcrop.flight.link import VehicleLink  # noqa: E402

BUILD = os.environ.get(PX4_SITL_ENV)
needs_px4 = pytest.mark.skipif(
    not BUILD, reason=f"{PX4_SITL_ENV} does not name a PX4 SITL build folder"
)
REPO = Path(__file__).resolve().parents[1]
OUTCROP = str(Path(sys.executable).with_name("outcrop"))


def test_a_folder_that_is_not_a_px4_build_is_named_in_one_line(tmp_path: Path) -> None:
    assert "no executable bin/px4" in (check_build(tmp_path) or "")
    with pytest.raises(Px4SitlError, match="not a PX4 SITL build folder"):
        Px4Sitl(tmp_path)


@needs_px4
def test_px4_takes_off_on_its_own_terms_and_lands() -> None:
    async def fly(px4: Px4Sitl) -> None:
        link = await wait_within(VehicleLink.connect(px4.url, timeout_s=20.0), 30.0)
        async with link:
            await wait_within(link.wait_healthy(30.0), 40.0)
            at_start = (await link.telemetry()).position_W
            home = await wait_within(link.home_W(10.0), 20.0)
            assert float(np.linalg.norm(home[:2] - at_start[:2])) < 1.0  # where it stands
            await wait_within(link.arm(), 20.0)
            await wait_within(link.takeoff(2.5, 25.0), 40.0)
            state = await link.telemetry()
            assert state.landed_state == "IN_AIR" and state.flight_mode == "HOLD"
            assert abs(state.relative_altitude_m - 2.5) <= 0.5
            assert abs(state.position_W[2] - (await link.home_W(1.0))[2] - 2.5) <= 0.5
            await wait_within(link.land(40.0), 50.0)
            assert (await link.telemetry()).landed_state == "ON_GROUND"

    assert BUILD is not None
    with Px4Sitl(BUILD) as px4:
        pid = px4.pid
        asyncio.run(fly(px4))
    assert pid is not None and not Path(f"/proc/{pid}").exists()  # stopped and reaped


@needs_px4
def test_outcrop_fly_reaches_a_goal_past_a_wall_on_px4(tmp_path: Path) -> None:
    scene = tmp_path / "hop.json"
    scene.write_text(
        json.dumps(
            {
                "bounds": {"min": [-4, -6, 0], "max": [16, 6, 6]},
                "start": [0, 0, 2.5],
                "goal": [10, 0, 2.5],
                "vehicle": {"radius_m": 0.3},
                "obstacles": [{"type": "box", "center": [5, 0, 2], "size": [1, 3, 4]}],
            }
        )
    )
    assert BUILD is not None
    with Px4Sitl(BUILD) as px4:
        run = subprocess.run(
            [OUTCROP, "fly", "--connect", px4.url, "--synthetic-depth", str(scene),
             "--connect-timeout-s", "20", "--out", str(tmp_path / "rec")],
            capture_output=True, text=True, timeout=300, check=False, cwd=REPO,
        )  # fmt: skip
    summary = json.loads(run.stdout)
    assert summary["status"] == "REACHED", run.stderr[-2000:]
    assert summary["min_clearance_m"] > 0.0


def test_a_bench_scene_is_shifted_to_start_over_px4s_origin() -> None:
    from outcrop.flight.bench.px4_flights import at_px4_origin
    from outcrop.planning.scenarios import generate
    from outcrop.planning.scene import scene_from_dict

    data = generate("window", 3)
    moved = scene_from_dict(at_px4_origin(data))
    original = scene_from_dict(data)
    shift = np.array([data["start"][0], data["start"][1], 0.0])
    np.testing.assert_allclose(moved.start_W[:2], 0.0, atol=1e-12)
    np.testing.assert_allclose(moved.goal_W, original.goal_W - shift)
    np.testing.assert_allclose(moved.bounds_min_W, original.bounds_min_W - shift)
    probe = original.goal_W + [0.3, -0.2, 0.1]  # the same distances to the rock
    assert moved.geometry.nearest_distance(probe - shift) == pytest.approx(
        original.geometry.nearest_distance(probe)
    )


def test_the_px4_bench_names_a_wrong_build_folder_in_one_line(tmp_path: Path) -> None:
    run = subprocess.run(
        [OUTCROP, "bench", "flight", "--seeds", "1", "--px4", str(tmp_path), "--out",
         str(tmp_path / "b")],
        capture_output=True, text=True, timeout=120, check=False, cwd=REPO,
    )  # fmt: skip
    assert run.returncode == 2
    assert run.stderr.strip() == (
        f"outcrop bench: --px4 {tmp_path}: not a PX4 SITL build folder (no executable bin/px4)"
    )


@needs_px4
def test_a_bench_flight_on_px4_reports_as_the_embedded_one() -> None:
    from outcrop.flight.bench.px4_flights import fly_px4_bench_scene

    assert BUILD is not None
    figures = fly_px4_bench_scene("u-trap", 0, "realsense-d435", Path(BUILD))
    assert figures["status"] == "REACHED" and not figures["crashed"], figures["reason"]
    assert figures["min_clearance_m"] > 0.0 and figures["latency_ms"]
