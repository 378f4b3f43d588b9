"""Hold the set point harder than PX4's position loop does: the navigator's own position
gain across the direction of motion, and the estimate's drift fed forward.

PX4's position estimate drifts unlike its velocity estimate (on PX4 SITL by 0.2 m/s RMS,
up to 0.5 m/s; ``outcrop.flight.sim.dynamics``), and its position loop (``MPC_XY_P``
0.95 1/s) is content with the velocity it sees: a held set point is missed by the drift
over that gain, tenths of a metre — beside rock, a touch.  The companion computer sees the
position, so it adds ``gain`` times the position error to the velocity feed-forward: the
whole error when holding, the error across the path when moving (along it, the path
follower's lead sets the pace).  The sum of both gains stays below what PX4's velocity
loop (its time constant about 0.55 s) follows without ringing.

That gain only shrinks the error a drift leaves (drift / total gain: 0.2 m at 0.5 m/s).
The drift itself shows in the telemetry: the position moves faster than the velocity
says.  So the companion computer also estimates it — the finite difference of the
positions less the mean of the velocities, low-passed over ``drift_tau_s`` (the drift is
correlated over 4-6 s on PX4 SITL; a jump of the estimate is left out) — and subtracts it
from the velocity feed-forward, the whole of it when holding, across the path when moving
(as the gain): PX4's velocity loop then moves the vehicle against the drift before a
position error builds up (:class:`PositionAssist`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["DriftObserver", "PositionAssist", "assisted_velocity"]

_MOVING_M_S = 0.05  # slower than this, the set point is held
_JUMP_M_S = 3.0  # a position that moved this much faster than the velocity says: a reset
_MAX_GAP_S = 0.5  # telemetry further apart: the drift is estimated afresh


def assisted_velocity(
    target_W: NDArray[np.float64],
    velocity_W: NDArray[np.float64],
    position_W: NDArray[np.float64],
    gain_1_s: float,
    limit_m_s: float,
) -> NDArray[np.float64]:
    """The velocity feed-forward to send with the position set point ``target_W``: the
    command's ``velocity_W`` plus ``gain_1_s`` × the error (across the motion), at most
    ``limit_m_s`` of it [m/s], world ENU."""
    push = gain_1_s * _across(np.asarray(target_W, dtype=np.float64) - position_W, velocity_W)
    norm = float(np.linalg.norm(push))
    if norm > limit_m_s:
        push *= limit_m_s / norm
    return np.asarray(velocity_W, dtype=np.float64) + push


def _across(vector_W: NDArray[np.float64], velocity_W: NDArray[np.float64]) -> NDArray[np.float64]:
    """``vector_W`` less its part along ``velocity_W`` (all of it when slower than
    ``_MOVING_M_S``: holding)."""
    speed = float(np.linalg.norm(velocity_W))
    if speed <= _MOVING_M_S:
        return vector_W
    along = np.asarray(velocity_W, dtype=np.float64) / speed
    return vector_W - float(vector_W @ along) * along


class DriftObserver:
    """How much faster the position estimate moves than the velocity estimate says [m/s,
    world ENU]: the finite difference of the positions less the mean of the velocities,
    low-passed over ``tau_s`` [s], at most ``limit_m_s`` [m/s].  A sample that moved more
    than ``_JUMP_M_S`` faster (an estimate reset) is left out; one more than ``_MAX_GAP_S``
    after the last starts afresh."""

    def __init__(self, tau_s: float, limit_m_s: float) -> None:
        self.tau_s, self.limit_m_s = tau_s, limit_m_s
        self.drift_W = np.zeros(3)
        self._last: tuple[float, NDArray[np.float64], NDArray[np.float64]] | None = None

    def update(
        self, time_s: float, position_W: NDArray[np.float64], velocity_W: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Take one telemetry sample; the drift now, (3,) [m/s]."""
        p, v = np.array(position_W, dtype=np.float64), np.array(velocity_W, dtype=np.float64)
        last, self._last = self._last, (time_s, p, v)
        if last is None or not np.all(np.isfinite(p)) or not np.all(np.isfinite(v)):
            return self.drift_W
        dt = time_s - last[0]
        if not 0.0 < dt <= _MAX_GAP_S:
            self.drift_W = np.zeros(3)
            return self.drift_W
        raw = (p - last[1]) / dt - 0.5 * (v + last[2])
        if float(np.linalg.norm(raw)) > _JUMP_M_S:
            return self.drift_W
        drift = self.drift_W + dt / (self.tau_s + dt) * (raw - self.drift_W)
        norm = float(np.linalg.norm(drift))
        self.drift_W = drift * (self.limit_m_s / norm) if norm > self.limit_m_s else drift
        return self.drift_W


class PositionAssist:
    """The velocity feed-forward sent with each position set point: the command's, plus
    the position gain across the motion (:func:`assisted_velocity`), less the estimate's
    drift across the motion (:class:`DriftObserver`; ``drift_tau_s`` 0: none); holding, the
    whole error and the whole drift.

    Parameters
    ----------
    gain_1_s, limit_m_s : float
        The position gain [1/s] and the most it adds [m/s].
    drift_tau_s, drift_limit_m_s : float
        The drift's low-pass time constant [s] and the most of it fed forward [m/s].
    """

    def __init__(
        self, gain_1_s: float, limit_m_s: float, drift_tau_s: float, drift_limit_m_s: float
    ) -> None:
        self.gain_1_s, self.limit_m_s = gain_1_s, limit_m_s
        self.drift = DriftObserver(drift_tau_s, drift_limit_m_s) if drift_tau_s > 0 else None

    def velocity(
        self,
        time_s: float,
        target_W: NDArray[np.float64],
        velocity_W: NDArray[np.float64],
        position_W: NDArray[np.float64],
        measured_velocity_W: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """The feed-forward for set point ``target_W`` moving at ``velocity_W``, at the
        telemetry (``position_W``, ``measured_velocity_W``) of ``time_s`` [m/s, world ENU]."""
        out = assisted_velocity(target_W, velocity_W, position_W, self.gain_1_s, self.limit_m_s)
        if self.drift is not None:
            # along the path the follower's reference sets the pace
            out = out - _across(
                self.drift.update(time_s, position_W, measured_velocity_W), velocity_W
            )
        return out
