"""Point-mass quadrotor dynamics in world ENU for the simulated vehicle.

The vehicle is a point mass whose acceleration is commanded by a cascaded P controller,

    v_cmd = v_ff + k_p (p_sp - p),          |v_cmd,xy| <= v_max,xy, v_cmd,z in [-v_down, v_up]
    a_cmd = k_v (v_cmd - v),                |a_cmd,xy| <= a_max,xy, |a_cmd,z| <= a_max,z
    dv/dt = a_cmd + a_gust,

with ``k_p`` [1/s], ``k_v`` [1/s], and a seeded gust acceleration ``a_gust`` [m/s^2] that is
an Ornstein-Uhlenbeck process (time constant ``gust_tau_s``, standard deviation
``gust_std_m_s2``). Yaw (ENU, counter-clockwise from east) turns toward its set point at
most at ``max_yaw_rate_rad_s``. Roll and pitch are the tilt of the thrust vector that the
commanded acceleration needs (``a_cmd + g e_z``), expressed in the heading frame. The ground
(z = 0) stops any downward motion.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["DynamicsConfig", "PointMassQuad", "Setpoint"]

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class DynamicsConfig:
    """Limits and gains of the point-mass quadrotor, in physical units."""

    max_speed_xy_m_s: float = 5.0
    max_speed_up_m_s: float = 3.0
    max_speed_down_m_s: float = 1.5
    max_accel_xy_m_s2: float = 4.0
    max_accel_z_m_s2: float = 3.0
    max_yaw_rate_rad_s: float = np.radians(90.0)
    position_gain_1_s: float = 1.0
    velocity_gain_1_s: float = 3.0
    gust_std_m_s2: float = 0.0
    gust_tau_s: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in (
            "max_speed_xy_m_s",
            "max_speed_up_m_s",
            "max_speed_down_m_s",
            "max_accel_xy_m_s2",
            "max_accel_z_m_s2",
            "max_yaw_rate_rad_s",
            "position_gain_1_s",
            "velocity_gain_1_s",
            "gust_tau_s",
        ):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not np.isfinite(self.gust_std_m_s2) or self.gust_std_m_s2 < 0.0:
            raise ValueError(f"gust_std_m_s2 must be finite and >= 0, got {self.gust_std_m_s2}")


@dataclass(frozen=True)
class Setpoint:
    """What the vehicle tracks, world ENU. ``None`` fields are not controlled.

    position_W : (3,) float64, metres, world ENU, or None; a NaN axis is not controlled
    velocity_W : (3,) float64, m/s, world ENU, or None (feed-forward when a position is
        set); a NaN axis counts as zero
    yaw_rad : ENU yaw, counter-clockwise from east, or None
    yaw_rate_rad_s : ENU yaw rate, counter-clockwise, used when ``yaw_rad`` is None
    """

    position_W: NDArray[np.float64] | None = None
    velocity_W: NDArray[np.float64] | None = None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None


def _clip_norm(vector: NDArray[np.float64], limit: float) -> NDArray[np.float64]:
    norm = float(np.linalg.norm(vector))
    return vector if norm <= limit else vector * (limit / norm)


@dataclass
class PointMassQuad:
    """State of the point-mass quadrotor (world ENU) and its integrator."""

    config: DynamicsConfig = field(default_factory=DynamicsConfig)
    position_W: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    velocity_W: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    accel_cmd_W: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = np.pi / 2.0
    yaw_rate_rad_s: float = 0.0
    gust_W: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    drift_W: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    """An estimate drift: how much faster the position moves than the velocity says [m/s]
    (zero unless set: ``outcrop bench response`` replays PX4 SITL's)."""

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.config.seed)

    @property
    def is_on_ground(self) -> bool:
        """True when the vehicle rests on the ground plane z = 0."""
        return bool(self.position_W[2] <= 1e-3 and abs(self.velocity_W[2]) < 0.1)

    def roll_pitch_rad(self) -> tuple[float, float]:
        """Roll and pitch (PX4 FRD convention: roll right-wing-down, pitch nose-up positive)
        that tilt the thrust toward the commanded acceleration."""
        a = self.accel_cmd_W
        cos_yaw, sin_yaw = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        forward = a[0] * cos_yaw + a[1] * sin_yaw
        left = -a[0] * sin_yaw + a[1] * cos_yaw
        vertical = max(GRAVITY_M_S2 + a[2], 0.1)
        pitch = -float(np.arctan2(forward, vertical))
        roll = -float(np.arctan2(left * np.cos(pitch), vertical))
        return roll, pitch

    def step(self, dt_s: float, setpoint: Setpoint | None, motors_on: bool) -> None:
        """Advance the state by ``dt_s`` seconds toward ``setpoint``.

        With the motors off (or no set point) the vehicle falls under gravity onto the
        ground and stays there.
        """
        cfg = self.config
        if cfg.gust_std_m_s2 > 0.0:
            decay = np.exp(-dt_s / cfg.gust_tau_s)
            self.gust_W = decay * self.gust_W + cfg.gust_std_m_s2 * np.sqrt(
                1.0 - decay**2
            ) * self._rng.standard_normal(3)
        if motors_on and setpoint is not None:
            v_cmd = np.zeros(3)
            if setpoint.velocity_W is not None:
                v_cmd = np.nan_to_num(setpoint.velocity_W, nan=0.0)
            if setpoint.position_W is not None:
                error_W = np.nan_to_num(setpoint.position_W - self.position_W, nan=0.0)
                v_cmd = v_cmd + cfg.position_gain_1_s * error_W
            v_cmd[:2] = _clip_norm(v_cmd[:2], cfg.max_speed_xy_m_s)
            v_cmd[2] = np.clip(v_cmd[2], -cfg.max_speed_down_m_s, cfg.max_speed_up_m_s)
            a_cmd = cfg.velocity_gain_1_s * (v_cmd - self.velocity_W)
            a_cmd[:2] = _clip_norm(a_cmd[:2], cfg.max_accel_xy_m_s2)
            a_cmd[2] = np.clip(a_cmd[2], -cfg.max_accel_z_m_s2, cfg.max_accel_z_m_s2)
            self.accel_cmd_W = a_cmd
            accel = a_cmd + (0.0 if self.is_on_ground else 1.0) * self.gust_W
            if setpoint.yaw_rad is not None:
                error = (setpoint.yaw_rad - self.yaw_rad + np.pi) % (2.0 * np.pi) - np.pi
                max_step = cfg.max_yaw_rate_rad_s * dt_s
                turn = float(np.clip(error, -max_step, max_step))
                self.yaw_rate_rad_s = turn / dt_s
                self.yaw_rad = float((self.yaw_rad + turn + np.pi) % (2.0 * np.pi) - np.pi)
            elif setpoint.yaw_rate_rad_s is not None:
                rate = float(
                    np.clip(
                        setpoint.yaw_rate_rad_s, -cfg.max_yaw_rate_rad_s, cfg.max_yaw_rate_rad_s
                    )
                )
                self.yaw_rate_rad_s = rate
                self.yaw_rad = float((self.yaw_rad + rate * dt_s + np.pi) % (2.0 * np.pi) - np.pi)
            else:
                self.yaw_rate_rad_s = 0.0
        else:
            self.accel_cmd_W = np.zeros(3)
            self.yaw_rate_rad_s = 0.0
            accel = np.array([0.0, 0.0, -GRAVITY_M_S2])
        self.velocity_W = self.velocity_W + accel * dt_s
        self.position_W = self.position_W + (self.velocity_W + self.drift_W) * dt_s
        if self.position_W[2] <= 0.0:
            self.position_W[2] = 0.0
            if self.velocity_W[2] < 0.0:
                self.velocity_W = np.zeros(3)
        if self.position_W[2] <= 1e-3 and not (motors_on and self.accel_cmd_W[2] > 0.0):
            self.velocity_W[:2] = 0.0

    def freeze(self) -> None:
        """Stop all motion (after a crash)."""
        self.velocity_W = np.zeros(3)
        self.accel_cmd_W = np.zeros(3)
        self.yaw_rate_rad_s = 0.0
