"""Quadrotor dynamics in world ENU for the simulated vehicle, with PX4's controller structure.

The vehicle is a point mass flown by PX4's multicopter position controller
(``mc_pos_control``'s ``PositionControl``, default parameters), so that it answers set
points as PX4 SITL's SIH quadrotor does (checked against recorded PX4 traces by
``outcrop bench response``):

    v_sp = v_ff + K_p (p_sp - p)                     position P (MPC_XY_P, MPC_Z_P); the
                                                     horizontal speed limit keeps the
                                                     position part first (MPC_XY_VEL_MAX)
    a_sp = K_vp (v_sp - v) + ∫ K_vi (v_sp - v) - K_vd dv/dt     velocity PID (MPC_*_VEL_*_ACC)
    thrust = tilt-limited (MPC_TILTMAX_AIR), hover-scaled (MPC_THR_HOVER), saturated with
             vertical priority (MPC_THR_MAX/MIN, MPC_THR_XY_MARG), anti-windup as PX4's

The thrust the vehicle produces follows that set point with a first-order lag (the
attitude loop for its horizontal part, the motors for its vertical part), and the body
feels SIH's first-order drag and a seeded gust acceleration (an Ornstein-Uhlenbeck
process: time constant ``gust_tau_s``, standard deviation ``gust_std_m_s2``).

PX4's estimate drifts: on PX4 SITL the position estimate moves by up to half a metre per
second unlike its own velocity estimate (GPS and barometer noise through EKF2), so the
controller, content with the velocity it sees, lets the vehicle wander tenths of a metre
off a held set point.  The position here moves by the velocity plus ``drift_W``, an
Ornstein-Uhlenbeck process whose size and time constant were measured on the recorded PX4
SITL traces (``datasets/px4_response``: RMS 0.21 m/s per horizontal axis, 0.14 m/s up,
correlated over 4-6 s; the defaults are a little larger).

Yaw (ENU, counter-clockwise from east) turns toward its set point at ``yaw_gain_1_s``
times the error, at most at ``max_yaw_rate_rad_s``, through the rate loop's lag.  Roll and
pitch are the tilt of the produced thrust, in the heading frame.  The ground (z = 0) stops
any downward motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import NDArray

__all__ = ["DynamicsConfig", "PointMassQuad", "Setpoint"]

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class DynamicsConfig:
    """Gains and limits (PX4's defaults, named after its parameters) and the airframe's
    physics (SIH's quadrotor), in physical units."""

    position_gain_xy_1_s: float = 0.95  # MPC_XY_P
    position_gain_z_1_s: float = 1.0  # MPC_Z_P
    velocity_p_xy_1_s: float = 1.8  # MPC_XY_VEL_P_ACC
    velocity_i_xy_1_s2: float = 0.4  # MPC_XY_VEL_I_ACC
    velocity_d_xy: float = 0.2  # MPC_XY_VEL_D_ACC
    velocity_p_z_1_s: float = 4.0  # MPC_Z_VEL_P_ACC
    velocity_i_z_1_s2: float = 2.0  # MPC_Z_VEL_I_ACC
    velocity_d_z: float = 0.0  # MPC_Z_VEL_D_ACC
    max_speed_xy_m_s: float = 12.0  # MPC_XY_VEL_MAX
    max_speed_up_m_s: float = 3.0  # MPC_Z_VEL_MAX_UP
    max_speed_down_m_s: float = 1.5  # MPC_Z_VEL_MAX_DN
    max_tilt_rad: float = math.radians(45.0)  # MPC_TILTMAX_AIR
    hover_thrust: float = 0.5  # MPC_THR_HOVER
    min_thrust: float = 0.12  # MPC_THR_MIN
    max_thrust: float = 1.0  # MPC_THR_MAX
    thrust_xy_margin: float = 0.3  # MPC_THR_XY_MARG
    accel_filter_hz: float = 5.0  # MPC_VELD_LP: the D term's acceleration estimate
    tilt_time_constant_s: float = 0.25  # the attitude loop's: 1 / MC_ROLL_P
    thrust_time_constant_s: float = 0.05  # SIH_T_TAU
    drag_1_s: float = 1.0  # SIH_KDV / SIH_MASS
    yaw_gain_1_s: float = 2.8  # MC_YAW_P
    yaw_rate_time_constant_s: float = 0.25  # the yaw rate loop's lag, fitted to PX4 SITL's
    max_yaw_rate_rad_s: float = math.radians(200.0)  # MC_YAWRATE_MAX
    drift_std_xy_m_s: float = 0.24  # PX4 SITL's estimate drift (see the module)
    drift_std_z_m_s: float = 0.14
    drift_tau_s: float = 5.0
    gust_std_m_s2: float = 0.0
    gust_tau_s: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        may_be_zero = {"velocity_d_xy", "velocity_d_z", "velocity_i_xy_1_s2",
                       "velocity_i_z_1_s2", "drag_1_s", "gust_std_m_s2", "drift_std_xy_m_s",
                       "drift_std_z_m_s", "seed"}  # fmt: skip
        for item in fields(self):
            value = getattr(self, item.name)
            if item.name == "seed":
                continue
            if (
                not np.isfinite(value)
                or value < 0.0
                or (value == 0.0 and item.name not in may_be_zero)
            ):
                bound = ">= 0" if item.name in may_be_zero else "> 0"
                raise ValueError(f"{item.name} must be finite and {bound}, got {value}")
        if not self.min_thrust < self.hover_thrust < self.max_thrust <= 1.0:
            raise ValueError(
                "the thrusts must be 0 < min_thrust < hover_thrust < max_thrust <= 1, got "
                f"{self.min_thrust}, {self.hover_thrust}, {self.max_thrust}"
            )
        if self.max_tilt_rad >= math.pi / 2.0:
            raise ValueError(f"max_tilt_rad must be < pi/2, got {self.max_tilt_rad}")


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


def _constrain_xy(
    first: NDArray[np.float64], second: NDArray[np.float64], limit: float
) -> NDArray[np.float64]:
    """``first + second`` within ``limit`` in norm, ``first`` kept first (PX4's
    ``ControlMath::constrainXY``)."""
    total = first + second
    if np.linalg.norm(total) <= limit:
        return total
    first_norm = float(np.linalg.norm(first))
    if first_norm >= limit or np.linalg.norm(second - first) < 1e-3:
        return first * (limit / first_norm) if first_norm > 1e-9 else np.zeros(2)
    second_norm = float(np.linalg.norm(second))
    if first_norm < 1e-3:
        return second * (limit / second_norm)
    unit = second / second_norm  # first + s unit, as long as the limit allows
    along = float(unit @ first)
    scale = -along + math.sqrt(along**2 - first_norm**2 + limit**2)
    return first + scale * unit


def _wrap(angle_rad: float) -> float:
    return float((angle_rad + math.pi) % (2.0 * math.pi) - math.pi)


@dataclass
class PointMassQuad:
    """State of the simulated quadrotor (world ENU): the point mass, the thrust it
    produces, and PX4's controller state (velocity integral, acceleration estimate)."""

    config: DynamicsConfig = field(default_factory=DynamicsConfig)
    position_W: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    velocity_W: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = np.pi / 2.0
    yaw_rate_rad_s: float = 0.0
    gust_W: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    drift_W: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    """The estimate's drift: how much faster the position moves than the velocity says
    [m/s] (an Ornstein-Uhlenbeck process; set it directly with zero ``drift_std_*``)."""

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.config.seed)
        self.thrust_W = np.array([0.0, 0.0, GRAVITY_M_S2])
        """Specific thrust the vehicle produces [m/s^2], world ENU (hovering: g up)."""
        self._velocity_integral_W = np.zeros(3)
        self._accel_estimate_W = np.zeros(3)

    @property
    def is_on_ground(self) -> bool:
        """True when the vehicle rests on the ground plane z = 0."""
        return bool(self.position_W[2] <= 1e-3 and abs(self.velocity_W[2]) < 0.1)

    def roll_pitch_rad(self) -> tuple[float, float]:
        """Roll and pitch (PX4 FRD convention: roll right-wing-down, pitch nose-up positive)
        of the produced thrust."""
        a = self.thrust_W
        cos_yaw, sin_yaw = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        forward = a[0] * cos_yaw + a[1] * sin_yaw
        left = -a[0] * sin_yaw + a[1] * cos_yaw
        vertical = max(float(a[2]), 0.1)
        pitch = -float(np.arctan2(forward, vertical))
        roll = -float(np.arctan2(left * np.cos(pitch), vertical))
        return roll, pitch

    def _thrust_setpoint(self, dt_s: float, setpoint: Setpoint) -> NDArray[np.float64]:
        """PX4's position and velocity control: the specific thrust wanted [m/s^2], ENU."""
        cfg = self.config
        v_ff = np.zeros(3) if setpoint.velocity_W is None else np.nan_to_num(setpoint.velocity_W)
        v_pos = np.zeros(3)
        if setpoint.position_W is not None:
            gains = np.array([cfg.position_gain_xy_1_s] * 2 + [cfg.position_gain_z_1_s])
            v_pos = np.nan_to_num(gains * (setpoint.position_W - self.position_W), nan=0.0)
        v_sp = np.empty(3)
        v_sp[:2] = _constrain_xy(v_pos[:2], v_ff[:2], cfg.max_speed_xy_m_s)
        v_sp[2] = np.clip(v_pos[2] + v_ff[2], -cfg.max_speed_down_m_s, cfg.max_speed_up_m_s)
        p = np.array([cfg.velocity_p_xy_1_s] * 2 + [cfg.velocity_p_z_1_s])
        i = np.array([cfg.velocity_i_xy_1_s2] * 2 + [cfg.velocity_i_z_1_s2])
        d = np.array([cfg.velocity_d_xy] * 2 + [cfg.velocity_d_z])
        self._velocity_integral_W[2] = np.clip(
            self._velocity_integral_W[2], -GRAVITY_M_S2, GRAVITY_M_S2
        )
        error = v_sp - self.velocity_W
        accel = p * error + self._velocity_integral_W - d * self._accel_estimate_W
        # tilt-limited thrust direction (horizontal and vertical acceleration decoupled)
        direction = np.array([accel[0], accel[1], GRAVITY_M_S2])
        direction /= np.linalg.norm(direction)
        if math.acos(min(direction[2], 1.0)) > cfg.max_tilt_rad:
            horizontal = direction[:2] / max(np.linalg.norm(direction[:2]), 1e-12)
            direction = np.array(
                [*(math.sin(cfg.max_tilt_rad) * horizontal), math.cos(cfg.max_tilt_rad)]
            )
        thrust_up = (accel[2] + GRAVITY_M_S2) * cfg.hover_thrust / GRAVITY_M_S2
        thrust = direction * max(thrust_up / direction[2], cfg.min_thrust)
        # vertical first, with a horizontal margin
        xy_norm = float(np.linalg.norm(thrust[:2]))
        z_max = math.sqrt(cfg.max_thrust**2 - min(xy_norm, cfg.thrust_xy_margin) ** 2)
        thrust[2] = min(thrust[2], z_max)
        xy_max = math.sqrt(max(cfg.max_thrust**2 - thrust[2] ** 2, 0.0))
        if xy_norm > xy_max:
            thrust[:2] *= xy_max / xy_norm
        if (thrust[2] <= cfg.min_thrust and error[2] <= 0.0) or (
            thrust[2] >= cfg.max_thrust and error[2] >= 0.0
        ):
            error[2] = 0.0  # vertical anti-windup
        produced_xy = thrust[:2] * GRAVITY_M_S2 / cfg.hover_thrust
        if accel[:2] @ accel[:2] > produced_xy @ produced_xy:  # horizontal tracking anti-windup
            error[:2] -= 2.0 / cfg.velocity_p_xy_1_s * (accel[:2] - produced_xy)
        self._velocity_integral_W += i * error * dt_s
        return thrust * GRAVITY_M_S2 / cfg.hover_thrust

    def _turn(self, dt_s: float, setpoint: Setpoint) -> None:
        cfg = self.config
        if setpoint.yaw_rad is not None:
            rate = cfg.yaw_gain_1_s * _wrap(setpoint.yaw_rad - self.yaw_rad)
        elif setpoint.yaw_rate_rad_s is not None:
            rate = setpoint.yaw_rate_rad_s
        else:
            rate = 0.0
        rate = float(np.clip(rate, -cfg.max_yaw_rate_rad_s, cfg.max_yaw_rate_rad_s))
        follow = min(dt_s / cfg.yaw_rate_time_constant_s, 1.0)
        self.yaw_rate_rad_s += follow * (rate - self.yaw_rate_rad_s)
        self.yaw_rad = _wrap(self.yaw_rad + self.yaw_rate_rad_s * dt_s)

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
        drift_std = np.array([cfg.drift_std_xy_m_s] * 2 + [cfg.drift_std_z_m_s])
        if np.any(drift_std > 0.0):
            decay = math.exp(-dt_s / cfg.drift_tau_s)
            self.drift_W = decay * self.drift_W + drift_std * math.sqrt(
                1.0 - decay**2
            ) * self._rng.standard_normal(3)
        if motors_on and setpoint is not None:
            wanted = self._thrust_setpoint(dt_s, setpoint)
            if self.is_on_ground and wanted[2] <= GRAVITY_M_S2:
                self._velocity_integral_W = np.zeros(3)  # PX4 resets it while landed
            lag = np.array([cfg.tilt_time_constant_s] * 2 + [cfg.thrust_time_constant_s])
            self.thrust_W = self.thrust_W + np.minimum(dt_s / lag, 1.0) * (wanted - self.thrust_W)
            self._turn(dt_s, setpoint)
            accel = self.thrust_W - [0.0, 0.0, GRAVITY_M_S2] - cfg.drag_1_s * self.velocity_W
            if not self.is_on_ground:
                accel = accel + self.gust_W
        else:
            self.thrust_W = np.zeros(3)
            self._velocity_integral_W = np.zeros(3)
            self.yaw_rate_rad_s = 0.0
            accel = np.array([0.0, 0.0, -GRAVITY_M_S2]) - cfg.drag_1_s * self.velocity_W
        before = self.velocity_W
        self.velocity_W = self.velocity_W + accel * dt_s
        airborne = not (self.is_on_ground or self.position_W[2] <= 0.0)
        self.position_W = self.position_W + (self.velocity_W + airborne * self.drift_W) * dt_s
        if self.position_W[2] <= 0.0:
            self.position_W[2] = 0.0
            if self.velocity_W[2] < 0.0:
                self.velocity_W = np.zeros(3)
        if self.position_W[2] <= 1e-3 and not (motors_on and accel[2] > 0.0):
            self.velocity_W[:2] = 0.0
        smoothing = 1.0 - math.exp(-2.0 * math.pi * cfg.accel_filter_hz * dt_s)
        measured = (self.velocity_W - before) / dt_s
        self._accel_estimate_W = self._accel_estimate_W + smoothing * (
            measured - self._accel_estimate_W
        )

    def freeze(self) -> None:
        """Stop all motion (after a crash)."""
        self.velocity_W = np.zeros(3)
        self.thrust_W = np.array([0.0, 0.0, GRAVITY_M_S2])
        self._velocity_integral_W = np.zeros(3)
        self.yaw_rate_rad_s = 0.0
