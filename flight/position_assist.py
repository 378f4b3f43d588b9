"""Hold the set point harder than PX4's position loop does: the navigator's own position
gain across the direction of motion.

PX4's position estimate drifts unlike its velocity estimate (on PX4 SITL by 0.2 m/s RMS,
up to 0.5 m/s; ``outcrop.flight.sim.dynamics``), and its position loop (``MPC_XY_P``
0.95 1/s) is content with the velocity it sees: a held set point is missed by the drift
over that gain, tenths of a metre — beside rock, a touch.  The companion computer sees the
position, so it adds ``gain`` times the position error to the velocity feed-forward: the
whole error when holding, the error across the path when moving (along it, the path
follower's lead sets the pace).  The sum of both gains stays below what PX4's velocity
loop (its time constant about 0.55 s) follows without ringing.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["assisted_velocity"]

_MOVING_M_S = 0.05  # slower than this, the set point is held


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
    error = np.asarray(target_W, dtype=np.float64) - position_W
    speed = float(np.linalg.norm(velocity_W))
    if speed > _MOVING_M_S:
        along = velocity_W / speed
        error = error - float(error @ along) * along
    push = gain_1_s * error
    norm = float(np.linalg.norm(push))
    if norm > limit_m_s:
        push *= limit_m_s / norm
    return np.asarray(velocity_W, dtype=np.float64) + push
