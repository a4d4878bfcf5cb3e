"""Analytic trajectories: position and ZYX-Euler attitude as sums of sinusoids, exact derivatives.

Every preset is, per coordinate (x, y, z, yaw, pitch, roll),

    f(t) = c + l t + sum_k A_k sin(w_k t + phi_k)

so position, velocity and acceleration, and the attitude angles and their rates, are
closed-form. The body angular rate follows exactly from the Euler rates (R = Rz(yaw)
Ry(pitch) Rx(roll)): the IMU measurements of eq. 27-28 are then analytic too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vio_cli.geometry.rigid import euler_zyx_rates_to_body_rate, euler_zyx_to_rotation
from vio_cli.simulation.config import TrajectoryConfig


@dataclass(frozen=True)
class SinusoidSum:
    """c + l t + sum A sin(w t + phi); value, first and second derivative."""

    constant: float = 0.0
    linear: float = 0.0
    terms: tuple[tuple[float, float, float], ...] = ()  # (A, w rad/s, phi rad)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        f = self.constant + self.linear * t
        df = np.full_like(t, self.linear)
        d2f = np.zeros_like(t)
        for A, w, phi in self.terms:
            s, c = np.sin(w * t + phi), np.cos(w * t + phi)
            f = f + A * s
            df = df + A * w * c
            d2f = d2f - A * w * w * s
        return f, df, d2f


@dataclass(frozen=True)
class Kinematics:
    """The true state at times t (seconds from the start): world position, velocity, acceleration,
    orientation R_WB and body angular rate."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    R: np.ndarray
    omega: np.ndarray


@dataclass(frozen=True)
class StillStart:
    """A time warp s(t) that holds the platform at rest for `still_s` seconds, then brings it to the
    preset's motion over `ramp_s` seconds: ds/dt = 0 before still_s, the smoothstep 3u^2 - 2u^3 of
    u = (t - still_s) / ramp_s during the ramp, 1 after. ds/dt and d2s/dt2 are continuous, so the
    acceleration (and the IMU's specific force) has no jump. The preset's motion is evaluated at s(t),
    its derivatives by the chain rule: still exactly analytic."""

    still_s: float = 0.0
    ramp_s: float = 0.0

    @property
    def delay_s(self) -> float:
        """t - s(t) once at full speed: how much longer the warped trajectory lasts."""
        return self.still_s + 0.5 * self.ramp_s if self.still_s > 0 else 0.0

    def warp(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, ds/dt, d2s/dt2) at t."""
        t = np.asarray(t, dtype=float)
        if self.still_s <= 0:
            return t, np.ones_like(t), np.zeros_like(t)
        T = self.ramp_s
        u = np.clip((t - self.still_s) / T, 0.0, 1.0) if T > 0 else (t >= self.still_s).astype(float)
        ramping = (u > 0) & (u < 1)
        s = np.where(u >= 1, t - self.delay_s, T * (u ** 3 - 0.5 * u ** 4))
        ds = 3 * u ** 2 - 2 * u ** 3
        d2s = np.where(ramping, 6 * u * (1 - u) / T if T > 0 else 0.0, 0.0)
        return s, ds, d2s


@dataclass(frozen=True)
class Trajectory:
    x: SinusoidSum
    y: SinusoidSum
    z: SinusoidSum
    yaw: SinusoidSum
    pitch: SinusoidSum
    roll: SinusoidSum
    duration_s: float
    still_start: StillStart = StillStart()

    def kinematics(self, t: np.ndarray) -> Kinematics:
        t = np.asarray(t, dtype=float)
        s, ds, d2s = self.still_start.warp(t)
        pos = [c.evaluate(s) for c in (self.x, self.y, self.z)]
        yaw, dyaw, _ = self.yaw.evaluate(s)
        pitch, dpitch, _ = self.pitch.evaluate(s)
        roll, droll, _ = self.roll.evaluate(s)
        # chain rule through s(t): v = p'(s) s', a = p''(s) s'^2 + p'(s) s''; the Euler rates scale by s'
        p_s = np.stack([q[1] for q in pos], axis=-1)
        p_ss = np.stack([q[2] for q in pos], axis=-1)
        return Kinematics(t=t,
                          p=np.stack([q[0] for q in pos], axis=-1),
                          v=p_s * ds[..., None],
                          a=p_ss * (ds ** 2)[..., None] + p_s * d2s[..., None],
                          R=euler_zyx_to_rotation(yaw, pitch, roll),
                          omega=euler_zyx_rates_to_body_rate(pitch, roll, dyaw * ds, dpitch * ds, droll * ds))

    def pose(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R_WB, p_WB) at t."""
        k = self.kinematics(t)
        return k.R, k.p


def path_length(traj_xyz: tuple[SinusoidSum, SinusoidSum, SinusoidSum], t_end: float, n: int = 20001) -> float:
    t = np.linspace(0.0, t_end, n)
    speed = np.linalg.norm(np.stack([c.evaluate(t)[1] for c in traj_xyz], axis=-1), axis=-1)
    return float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t)))


def _duration_for_length(xyz, length: float, nominal_speed: float) -> float:
    """The duration after which the path (arc) length reaches `length` (bisection on the arc length)."""
    lo, hi = 0.0, 2.0 * length / nominal_speed + 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if path_length(xyz, mid, n=4001) < length:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def build_trajectory(cfg: TrajectoryConfig) -> Trajectory:
    """The preset of `cfg` as an analytic Trajectory (duration from length_m or duration_s, delayed
    by a still start, then capped by max_duration_s)."""
    cx, cy, cz = cfg.center
    att = cfg.attitude
    two_pi = 2.0 * np.pi
    pitch = SinusoidSum(0.0, 0.0, ((np.deg2rad(att.pitch_amplitude_deg), two_pi * att.pitch_frequency_hz, 0.0),))
    roll = SinusoidSum(0.0, 0.0, ((np.deg2rad(att.roll_amplitude_deg), two_pi * att.roll_frequency_hz, 0.5),))
    if cfg.preset == "circle":
        c = cfg.circle
        w = c.speed / c.radius
        x = SinusoidSum(cx, 0.0, ((c.radius, w, np.pi / 2),))  # r cos(wt)
        y = SinusoidSum(cy, 0.0, ((c.radius, w, 0.0),))
        z = SinusoidSum(cz, 0.0, ((c.vertical_amplitude, c.vertical_cycles_per_loop * w, 0.0),))
        yaw = SinusoidSum(0.0, w)  # body x radial, outward: the camera faces the walls
        duration = _duration_for_length((x, y, z), cfg.length_m, c.speed)
    elif cfg.preset == "figure_eight":
        f = cfg.figure_eight
        w = f.angular_rate
        x = SinusoidSum(cx, 0.0, ((f.half_width, w, 0.0),))
        y = SinusoidSum(cy, 0.0, ((f.half_width / 2.0, 2.0 * w, 0.0),))
        z = SinusoidSum(cz, 0.0, ((f.vertical_amplitude, f.vertical_cycles_per_loop * w, 0.0),))
        yaw = SinusoidSum(0.0, w)
        duration = _duration_for_length((x, y, z), cfg.length_m, w * f.half_width)
    elif cfg.preset == "hover":
        h = cfg.hover
        w = two_pi * h.frequency_hz
        x = SinusoidSum(cx, 0.0, ((h.amplitude, w, 0.0),))
        y = SinusoidSum(cy, 0.0, ((h.amplitude, 1.31 * w, 1.0),))
        z = SinusoidSum(cz, 0.0, ((h.amplitude, 0.77 * w, 2.0),))
        yaw = SinusoidSum(np.deg2rad(h.yaw_deg), 0.0, ((np.deg2rad(h.yaw_amplitude_deg), 0.53 * w, 0.0),))
        duration = cfg.duration_s
    else:  # fast_rotation
        r = cfg.fast_rotation
        w = two_pi * r.frequency_hz
        x = SinusoidSum(cx, 0.0, ((r.amplitude, w, 0.0),))
        y = SinusoidSum(cy, 0.0, ((r.amplitude, 1.31 * w, 1.0),))
        z = SinusoidSum(cz, 0.0, ((r.amplitude, 0.77 * w, 2.0),))
        yaw = SinusoidSum(0.0, r.mean_yaw_rate,
                          ((r.yaw_oscillation_amplitude, two_pi * r.yaw_oscillation_frequency_hz, 0.0),))
        duration = cfg.duration_s
    still = StillStart(cfg.still_start_s, cfg.start_ramp_s)
    duration += still.delay_s  # the still start delays the whole motion: the path stays length_m long
    if cfg.max_duration_s is not None:
        duration = min(duration, cfg.max_duration_s)
    return Trajectory(x=x, y=y, z=z, yaw=yaw, pitch=pitch, roll=roll, duration_s=float(duration),
                      still_start=still)
