"""Frames placed at their capture time keep a wall thin during a fast yaw sweep
(``outcrop bench timesync``; its full table is in the README's numbers)."""

from __future__ import annotations

from outcrop.flight.bench.time_sync import sweep_thickness


def test_a_wall_seen_while_yawing_stays_thin_only_when_frames_are_placed_by_time() -> None:
    result = sweep_thickness(0.1, 0.1, duration_s=2.4)  # one sweep there and back, 100 ms late
    synced, late = result["interpolated"], result["at_arrival"]
    assert synced["voxels"] > 500 and late["voxels"] > 500
    assert synced["thickness_m"] <= 0.3  # the 0.1 m voxels either side of the face, and noise
    assert late["thickness_m"] >= synced["thickness_m"] + 0.3
    assert late["mean_offset_m"] > 2 * synced["mean_offset_m"]
