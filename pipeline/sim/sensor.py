"""Wrench sensing like the iiwa's estimate from joint torques (DESIGN.md, kuka2016 README).

The true wrench comes from MuJoCo's force/torque sensors at R (what the flange exerts on the
board); the robot reports the opposite: what the board applies to the robot, in the flange
frame (x along the board towards the person, z up). The sensor model then adds constant
offsets (undone by the kuka2016 calibration but for the residual the real log shows), noise in three parts per axis (white; a smooth
part, white noise through a critically damped second-order low-pass; a slow Ornstein–Uhlenbeck
drift) and a Ty bias that depends on joint 7 (the inverse of the Running2HMMs correction).
While the robot moves, the estimate also carries a vibration (the real log is smooth at
rest and rough as soon as the flange moves, whatever the force): two narrow-band sources along the
flange's x and y, scaled by how fast the flange moves (:func:`motion_gain`), each with its share in
the other axes (``vibration_from_fx`` / ``vibration_from_fy``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter

from pipeline.core.catalog import TICK_S
from pipeline.sim.config import SensorConfig

CHUNK = 1024  # samples of noise drawn at a time; draws are in a fixed order, so deterministic


def joint7(cfg: SensorConfig, yaw):
    """Joint-7 angle (rad) for flange yaw (rad); scalar or array."""
    return cfg.j7_at_zero_yaw + cfg.j7_per_yaw * yaw


def ty_bias(j7: float) -> float:
    """Ty error (N·m) that the Running2HMMs correction removes (kuka2016 README), for J7 (rad).

    The program subtracts 0.8·J7 for J7 > 0, 0.3·J7 for −1.3 < J7 < 0, and adds 0.3·J7 + 0.6
    for J7 < −1.3; the sensor adds the same so that the correction undoes it.
    """
    if j7 > 0:
        return 0.8 * j7
    if j7 > -1.3:
        return 0.3 * j7
    return -(0.3 * j7 + 0.6)


def vibration_ar2(hz: float, bandwidth_hz: float, dt_s: float) -> tuple[float, float]:
    """AR(2) coefficients (a1, a2) of a resonance at ``hz`` with half-power ``bandwidth_hz``, sampled every ``dt_s``."""
    radius = math.exp(-math.pi * bandwidth_hz * dt_s)
    return 2 * radius * math.cos(2 * math.pi * hz * dt_s), -radius * radius


def ar2_autocorrelation(a1: float, a2: float, lags: int) -> np.ndarray:
    """ρ(0..lags) of the AR(2) x_k = a1·x_{k−1} + a2·x_{k−2} + e_k."""
    rho = np.empty(lags + 1)
    rho[0] = 1.0
    if lags >= 1:
        rho[1] = a1 / (1 - a2)
    for k in range(2, lags + 1):
        rho[k] = a1 * rho[k - 1] + a2 * rho[k - 2]
    return rho


def roughness_gain(cfg: SensorConfig, sample_dt_s: float, tick_s: float = TICK_S) -> float:
    """var(r)/var(x) of the vibration x seen at the recognizer's ticks, r = x_k − (x_{k−1} + x_{k+1})/2.

    The identification measures the log's excess roughness r (``pipeline.studies.identify_results.MotionVibration``);
    the vibration's sd is that over this gain (:func:`vibration_sd_from_excess`).
    """
    step = max(1, round(tick_s / sample_dt_s))
    rho = ar2_autocorrelation(*vibration_ar2(cfg.vibration_hz, cfg.vibration_bandwidth_hz, sample_dt_s), 2 * step)
    return float(1.5 - 2 * rho[step] + 0.5 * rho[2 * step])


def vibration_sd_from_excess(cfg: SensorConfig, excess: float, sample_dt_s: float = 0.01) -> float:
    """The vibration's stationary sd (at full motion) whose ticks have the roughness variance ``excess``."""
    return math.sqrt(max(excess, 0.0) / roughness_gain(cfg, sample_dt_s))


def motion_gain(cfg: SensorConfig, speed_m_s: float) -> float:
    """Share of the full vibration at flange speed |v|: 1 − exp(−|v|/v0) (the yaw rate adds none: see docs/calibration.md)."""
    return 1.0 - math.exp(-abs(speed_m_s) / cfg.vibration_speed_scale_m_s)


class SensorModel:
    """Turns true wrenches (MuJoCo convention) into raw robot readings, one control sample at a time."""

    def __init__(self, cfg: SensorConfig, rng: np.random.Generator, sample_dt_s: float):
        self.cfg = cfg
        self.perfect = cfg.kind == "perfect"
        self._rng = rng
        self._dt = sample_dt_s
        self._white = np.asarray(cfg.white_sd, dtype=np.float64)
        # AR(1) form of the OU drift at the sample rate, stationary sd = drift_sd.
        self._phi = math.exp(-sample_dt_s / cfg.drift_tau_s)
        self._innov = np.asarray(cfg.drift_sd, dtype=np.float64) * math.sqrt(1 - self._phi**2)
        self._state = rng.standard_normal(6) * np.asarray(cfg.drift_sd)  # drift starts stationary
        # Smooth part: two equal AR(1) stages u ← a·u + q·e, y ← a·y + u per axis (a double pole,
        # the sampled critically damped low-pass); var(y) = q²(1 + a²)/(1 − a²)³ = smooth_sd².
        a = np.exp(-sample_dt_s / np.asarray(cfg.smooth_tau_s, dtype=np.float64))
        self._a = a
        self._q = np.asarray(cfg.smooth_sd, dtype=np.float64) * np.sqrt((1 - a * a) ** 3 / (1 + a * a))
        self._smooth = self._stationary_smooth(rng)  # (2, 6): u and y, drawn from their joint law
        self._errors: list[float] = []  # offset + white + smooth + drift, 6 values per sample, flat
        self._next = 0  # index in _errors of the next sample's first value
        self._offset = tuple(float(v) for v in cfg.offset)
        # what the calibration does not undo (the perfect sensor has none)
        self._biased_offset = np.asarray(cfg.offset, dtype=np.float64) + np.asarray(cfg.residual, dtype=np.float64)
        self._ty_bias = cfg.ty_bias == "running2hmms"
        self._j7_zero, self._j7_per_yaw = cfg.j7_at_zero_yaw, cfg.j7_per_yaw
        # Vibration while moving: its own stream (a child of rng: the other draws stay as they were),
        # none at all when its sd is zero.
        self._vibrates = not self.perfect and max(cfg.vibration_sd) > 0
        self._vib: list[float] = []
        if self._vibrates:
            self._vib_rng = rng.spawn(1)[0]
            a1, a2 = vibration_ar2(cfg.vibration_hz, cfg.vibration_bandwidth_hz, sample_dt_s)
            self._ar2 = (a1, a2)
            # unit stationary variance: var(x) = var(e)·(1 − a2)/((1 + a2)((1 − a2)² − a1²))
            self._vib_innov = math.sqrt((1 + a2) * ((1 - a2) ** 2 - a1 * a1) / (1 - a2))
            shape = np.array([cfg.vibration_from_fx, cfg.vibration_from_fy], dtype=np.float64)  # (2, 6)
            self._vib_shape = shape * np.asarray(cfg.vibration_sd, dtype=np.float64)[:, None]
            self._vib_state = np.zeros((2, 2))  # (source, last two samples); burnt in below
            self._v0 = cfg.vibration_speed_scale_m_s
            self._vib_source(256)

    def _vib_source(self, n: int) -> np.ndarray:
        """n samples of the two unit-variance AR(2) sources, (n, 2), continuing the state."""
        a1, a2 = self._ar2
        e = self._vib_rng.standard_normal((n, 2)) * self._vib_innov
        out = np.empty((n, 2))
        for j in range(2):
            x1, x2 = self._vib_state[j]
            zi = [a1 * x1 + a2 * x2, a2 * x1]  # lfilter's state for y = e + a1·y[-1] + a2·y[-2]
            out[:, j], _ = lfilter([1.0], [1.0, -a1, -a2], e[:, j], zi=zi)
            self._vib_state[j] = (out[-1, j], out[-2, j])
        return out

    def _stationary_smooth(self, rng: np.random.Generator) -> np.ndarray:
        """(u, y) per axis drawn from the two stages' stationary covariance: no start-up transient."""
        a2, q2 = self._a * self._a, self._q * self._q
        var_u = q2 / (1 - a2)
        cov = (a2 * var_u + q2) / (1 - a2)  # cov(u, y) = a²·cov + a²·var_u + q²
        var_y = (a2 * var_u + 2 * a2 * cov + q2) / (1 - a2)
        z = rng.standard_normal((2, 6))
        slope = cov / np.sqrt(np.where(var_u > 0, var_u, 1.0))
        return np.vstack([np.sqrt(var_u) * z[0], slope * z[0] + np.sqrt(np.maximum(var_y - slope**2, 0.0)) * z[1]])

    def _refill(self) -> None:
        white = self._rng.standard_normal((CHUNK, 6)) * self._white
        innov = self._rng.standard_normal((CHUNK, 6)) * self._innov
        drift, zf = lfilter([1.0], [1.0, -self._phi], innov, axis=0, zi=(self._phi * self._state)[None, :])
        self._state = zf[0]
        e = self._rng.standard_normal((CHUNK, 6)) * self._q
        smooth = np.empty((CHUNK, 6))
        for axis in range(6):  # per axis: lfilter takes one set of coefficients
            a = self._a[axis]
            u, _ = lfilter([1.0], [1.0, -a], e[:, axis], zi=[a * self._smooth[0, axis]])
            smooth[:, axis], _ = lfilter([1.0], [1.0, -a], u, zi=[a * self._smooth[1, axis]])
            self._smooth[0, axis], self._smooth[1, axis] = u[-1], smooth[-1, axis]
        white += smooth
        # one flat list of Python floats: a list per sample would be a thousand objects for the
        # garbage collector to track, and its collections cost the loop more than the indexing
        self._errors = (white + drift + self._biased_offset).ravel().tolist()
        if self._vibrates:
            self._vib = (self._vib_source(CHUNK) @ self._vib_shape).ravel().tolist()
        self._next = 0

    def read(self, sensordata, yaw: float, speed: float = 0.0) -> tuple[float, ...]:
        """Raw reading [fx, fy, fz, tx, ty, tz] (robot convention) from MuJoCo's ``sensordata``.

        ``speed``: the flange's speed (m/s), which sets the vibration's strength (:func:`motion_gain`).
        """
        # tolist(): Python floats (the same doubles) instead of numpy scalars, whose arithmetic
        # is several times slower here and in the controller that uses the reading.
        f0, f1, f2, t0, t1, t2 = sensordata.tolist() if isinstance(sensordata, np.ndarray) else sensordata
        if self.perfect:
            o = self._offset
            return (o[0] - f0, o[1] - f1, o[2] - f2, o[3] - t0, o[4] - t1, o[5] - t2)
        i = self._next
        if i >= len(self._errors):
            self._refill()
            i = 0
        e = self._errors
        self._next = i + 6
        bias = 0.0
        if self._ty_bias:
            j7 = self._j7_zero + self._j7_per_yaw * yaw
            bias = 0.8 * j7 if j7 > 0 else (0.3 * j7 if j7 > -1.3 else -(0.3 * j7 + 0.6))  # ty_bias(), inlined
        if self._vibrates:
            g = 1.0 - math.exp(-speed / self._v0)  # motion_gain(), inlined (speed >= 0)
            if g > 0.0:
                b = self._vib
                return (
                    e[i] + g * b[i] - f0,
                    e[i + 1] + g * b[i + 1] - f1,
                    e[i + 2] + g * b[i + 2] - f2,
                    e[i + 3] + g * b[i + 3] - t0,
                    e[i + 4] + g * b[i + 4] - t1 + bias,
                    e[i + 5] + g * b[i + 5] - t2,
                )
        return (e[i] - f0, e[i + 1] - f1, e[i + 2] - f2, e[i + 3] - t0, e[i + 4] - t1 + bias, e[i + 5] - t2)
