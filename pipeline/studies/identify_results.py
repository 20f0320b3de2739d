"""What the robot identification finds, and the thresholds it works with.

``pipeline identify`` (:mod:`pipeline.studies.identify`) reads the real kuka2016 log and estimates the rest
noise, the grip's mounting offset, the force–velocity relations and the servo lags of the robot that recorded
it (the admittance law of Table 2, eqs. 17–19). This module holds the estimators' settings
(:class:`IdentifyConfig`) and one frozen dataclass per estimate, gathered in :class:`RobotIdentification`,
which also says which ``sim:`` config simulates the identified robot (:meth:`RobotIdentification.sim_overrides`).
The estimators are in :mod:`pipeline.studies.identify_estimators`; kept apart from them so that the
re-simulation and the table read the results without the estimators' machinery.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.core.config import AXES
from pipeline.sim.config import RobotConfig, SensorConfig
from pipeline.sim.sensor import vibration_sd_from_excess

RESIDUAL_AXES = (
    "fx",
    "fy",
)  # horizontal forces: a level board's weight does not reach them (Tz: see docs/calibration.md, the sensor's residual)


# ----------------------------------------------------------------------------- configuration


@dataclass(frozen=True)
class IdentifyConfig:
    """Thresholds of the estimators (units in the names). Admittance law: Table 2 via RobotConfig."""

    robot: RobotConfig = field(default_factory=RobotConfig)
    # A tick repeating the previous tick's wrench and pose exactly is a held sample (the logger
    # missed a cycle); this many held ticks in a row make a gap, which ends a stretch.
    gap_min_held_ticks: int = 2
    settle_after_gap_s: float = 0.5  # the admittance state is unknown after a gap (m/b = 0.25 s)
    still_speed_m_s: float = 0.005
    still_yaw_rate_rad_s: float = 0.01
    still_min_s: float = 1.0
    window_s: float = 1.0  # fast/slow split of the rest noise
    unheld_min_abs_fz_n: float = 6.0  # |Fz| when the board hangs from the robot alone (diagnostic)
    speed_bins_m_s: tuple[float, ...] = (0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25)
    reference_speed_m_s: float = 0.1
    # Sideways stretches: no condition on the yaw rate by default, since in impedance mode a
    # lateral push at H also turns the board; the lateral law (Fy → v_y) is the same either way.
    sideways_max_yaw_rate_rad_s: float | None = None
    sideways_max_long_ratio: float = 0.5  # |v_x| <= ratio · |v_y| (flange frame)
    rate_bins_rad_s: tuple[float, ...] = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
    reference_rate_rad_s: float = 0.1
    min_bin_ticks: int = 10
    fit_min_speed_m_s: float = 0.03  # moving stretches for the x/y fit ...
    fit_min_rate_rad_s: float = 0.03  # ... and for the yaw fit
    fit_margin_s: float = 0.5  # moving stretches are widened by this much each side
    min_push_s: float = 0.2  # a sideways push lasts at least this long (Pushes)
    latencies_s: tuple[float, ...] = (0.0, 0.04, 0.08, 0.12, 0.16, 0.2, 0.24, 0.28, 0.32, 0.36, 0.4)
    noise_lags: int = 12  # tick lags of the autocovariance the noise model is fitted to
    smooth_tau_bounds_s: tuple[float, float] = (0.02, 3.0)
    # Candidate drift time constants (s): the still stretches last <= 35 s, so longer ones look alike.
    drift_taus_s: tuple[float, ...] = (10.0, 30.0, 100.0, 300.0)
    offset_min_abs_force_n: float = 3.0  # ticks with a sizeable force for the grip offset's regression

    def __post_init__(self):
        for name in (
            "still_speed_m_s",
            "still_yaw_rate_rad_s",
            "still_min_s",
            "window_s",
            "reference_speed_m_s",
            "reference_rate_rad_s",
            "fit_min_speed_m_s",
            "fit_min_rate_rad_s",
            "min_push_s",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0 (got {getattr(self, name)!r})")
        for name in ("speed_bins_m_s", "rate_bins_rad_s"):
            edges = getattr(self, name)
            if len(edges) < 2 or any(b <= a for a, b in zip(edges, edges[1:])):
                raise ValueError(f"{name} must be at least 2 increasing edges (got {edges!r})")
        if not self.latencies_s or min(self.latencies_s) < 0:
            raise ValueError(f"latencies_s must be non-negative (got {self.latencies_s!r})")
        if self.noise_lags < 1:
            raise ValueError(f"noise_lags must be >= 1 (got {self.noise_lags!r})")
        if not self.drift_taus_s or min(self.drift_taus_s) <= 0:
            raise ValueError(f"drift_taus_s must be positive (got {self.drift_taus_s!r})")


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True)
class RestNoise:
    """Calibrated wrench over still stretches; per axis in AXES order (N for f*, N·m for t*).

    ``total_sd``: sd of every still sample about the pooled mean; ``fast_sd``: sd within 1-s
    windows (pooled); ``slow_sd``: sd of the 1-s means less the fast part's share
    (sqrt(max(0, var(means) − fast²/n))). ``unheld_*``: the same restricted to stretches where
    the board hung from the robot alone (|Fz| large), i.e. the sensor without a hand on the board.
    ``step_sd``: sd of the change from one tick to the next (both fresh, same stretch);
    ``lag1``: lag-1 autocorrelation within stretches (each stretch's mean removed, pooled).
    ``model`` / ``unheld_model``: the noise model fitted to all / the unheld stretches (None
    when not fitted, as for the simulation check).
    """

    n_ticks: int
    n_stretches: int
    n_windows: int
    stretch_s: tuple[float, ...]
    total_sd: tuple[float, ...]
    fast_sd: tuple[float, ...]
    slow_sd: tuple[float, ...]
    unheld_n_ticks: int
    unheld_fast_sd: tuple[float, ...]
    unheld_slow_sd: tuple[float, ...]
    step_sd: tuple[float, ...]
    lag1: tuple[float, ...]
    model: NoiseFit | None
    unheld_model: NoiseFit | None
    # median calibrated Fz of the still ticks with the hand on the board and with the board let go:
    # their difference is the share of the board's weight the hand carried (the person model's weight_share)
    held_fz_n: float = math.nan
    unheld_fz_n: float = math.nan
    # median calibrated reading per axis of the still ticks with the board let go: on fx, fy what
    # the calibration leaves (the sensor's residual)
    unheld_median: tuple[float, ...] = ()


@dataclass(frozen=True)
class NoiseFit:
    """The sensor's noise model fitted per axis (AXES order) to still stretches.

    Model: white (sd ``white_sd``) + smooth (stationary sd ``smooth_sd``; white noise through a
    critically damped second-order low-pass of time constant ``smooth_tau_s``, autocorrelation
    (1 + t/τ)·e^(−t/τ)) + drift (Ornstein–Uhlenbeck, sd ``drift_sd``, time constant
    ``drift_tau_s``, one for all axes). Fitted by least squares (variances non-negative) to three
    statistics at once, each scaled by its measured value: the autocovariance at tick lags 0…``lags``
    within stretches (each stretch's mean removed), the tick-to-tick change's variance and the
    variance of the 1-s window means; the model's prediction of each is its exact expectation on
    the same ticks (mean removal and skipped held ticks included). τ per axis by a grid and a
    bounded search; ``drift_tau_s`` is the candidate with the least summed residual over the axes
    (Fz excluded: a hand's share of the weight), ``residual_by_drift_tau`` lists them.
    ``relative_residual``: per axis, the residual norm over the scaled statistics' norm.
    """

    lags: int
    drift_tau_s: float
    white_sd: tuple[float, ...]
    smooth_sd: tuple[float, ...]
    smooth_tau_s: tuple[float, ...]
    drift_sd: tuple[float, ...]
    relative_residual: tuple[float, ...]
    residual_by_drift_tau: dict[str, float]


@dataclass(frozen=True)
class GripOffset:
    """How far (m) the board's axis lies below the sensor's origin R, from torque against force.

    A force applied d below R (contract frame: x along the board towards the person, z up) makes
    tx = d·fy and ty = −d·fx about R. ``from_tx_m``: robust slope (soft-L1 least squares with an
    intercept, scale from the residuals' MAD) of Tx on Fy over fresh gap-free ticks with
    |Fy| >= ``offset_min_abs_force_n``; ``from_ty_m``: minus that of Ty on Fx (|Fx| above the same).
    ``r2_*``: 1 − var(residual)/var(torque) of each line. ``offset_m`` = ``from_tx_m``: Ty also
    carries the moment of the hand's lift, which the log does not separate from Fx.
    """

    n_tx: int
    n_ty: int
    from_tx_m: float
    from_ty_m: float
    r2_tx: float
    r2_ty: float
    offset_m: float


@dataclass(frozen=True)
class BinnedRelation:
    """Median |effort| per bin of |rate|, and a line ``effort = intercept + slope · rate`` through the bins.

    For the sideways relation rate is the flange-frame y speed (m/s) and effort |Fy| (N); for
    the yaw relation rate is the yaw rate (rad/s) and effort |Tz| (N·m). The line is fitted to
    bins with at least ``min_bin_ticks`` ticks, weighted by their tick counts.
    """

    rate_unit: str
    effort_unit: str
    bin_edges: tuple[float, ...]
    bin_ticks: tuple[int, ...]
    bin_median_effort: tuple[float | None, ...]
    n_ticks: int
    intercept: float | None
    slope: float | None
    reference_rate: float
    at_reference: float | None


@dataclass(frozen=True)
class Pushes:
    """Sideways pushes: runs of |v_y| >= ``fit_min_speed_m_s`` lasting >= ``min_push_s``, gap-free.

    Medians over the pushes of the duration (s), the peak |v_y| (m/s) and the peak |Fy| (N).
    How long a push lasts decides how much of it is transient (the force–velocity relation
    of a short push lies below the steady one: the robot lags the force).
    """

    n: int
    median_duration_s: float | None
    median_peak_speed_m_s: float | None
    median_peak_force_n: float | None


@dataclass(frozen=True)
class LagFit:
    """Least-squares servo fraction: measured velocity = sign · fraction · admittance velocity(t − latency).

    ``lag_s = −dt / ln(1 − fraction)`` with dt the control period. ``signs``: per fitted axis
    (x, y or yaw), +1 when the force pushes the flange its own way in these frames.
    ``r2``, ``residual_sd`` at the chosen latency; ``r2_zero_latency``, ``fraction_zero_latency``
    at latency 0 (the command structure with no dead time).
    ``mode_hypotheses``: R² (at the chosen latency) when the robot's mode is taken from each
    prediction column (rotation mode zeroes Fy, translation mode Tz) instead of impedance.
    """

    axes: tuple[str, ...]
    n_ticks: int
    fraction: float
    lag_s: float
    latency_s: float
    signs: tuple[int, ...]
    r2: float
    residual_sd: float
    fraction_zero_latency: float
    lag_zero_latency_s: float
    r2_zero_latency: float
    r2_by_latency: tuple[float, ...]
    mode_hypotheses: dict[str, float]


@dataclass(frozen=True)
class MotionVibration:
    """The wrench estimate's roughness while the robot moves, from the log's 25 Hz ticks.

    At rest the estimate is smooth; as soon as the flange moves it carries a vibration, in every
    axis, that follows the motion and not the force (docs/calibration.md, the sensor's vibration).
    Per tick with fresh neighbours, the roughness r = w_k − (w_{k−1} + w_{k+1})/2 per axis; its
    variance is modelled as still + excess · g², g = 1 − exp(−|v|/speed_scale) with |v| the
    flange speed; the scale by a grid (least squares on r² of Fx and Fy, each over its still
    variance), then per axis ``excess`` (N², N²·m²) by least squares. ``yaw_excess``: the excess a
    yaw term 1 − exp(−|ω|/yaw_scale) would add on Fx and Fy on top of it, for each yaw scale tried
    (``yaw_scales_rad_s``): negative (none) on this log. ``from_fx`` / ``from_fy``: per axis, the
    slope of r on Fx's / Fy's r over the moving ticks (|v| > 5 cm/s, both at once): the vibration's
    shape in the wrench (1 and 0 on fx and fy themselves; their r correlate by ``xy_corr``).
    """

    n_ticks: int
    n_moving_ticks: int
    still_sd: tuple[float, ...]  # r's sd at |v| < 3 mm/s and |ω| < 0.005 rad/s
    moving_sd: tuple[float, ...]  # r's sd at |v| > 5 cm/s
    speed_scale_m_s: float
    excess: tuple[float, ...]
    yaw_scales_rad_s: tuple[float, ...]
    yaw_excess: tuple[tuple[float, float], ...]
    from_fx: tuple[float, ...]
    from_fy: tuple[float, ...]
    xy_corr: float


@dataclass(frozen=True)
class RobotIdentification:
    """What :func:`identify` found; ``to_dict`` is JSON-able."""

    n_ticks: int
    tick_s: float
    rest: RestNoise
    sideways: BinnedRelation
    yaw: BinnedRelation
    servo_xy: LagFit
    servo_yaw: LagFit
    # Diagnostics: the sideways relation of the measured forces with the fitted model's velocity,
    # without latency and with the fitted latency (the dead time the table's second replay adds).
    sideways_model_zero_latency: BinnedRelation
    sideways_model_fitted_latency: BinnedRelation
    sideways_pushes: Pushes
    grip: GripOffset
    settings: dict
    vibration: MotionVibration | None = None

    def to_dict(self) -> dict:
        return _plain(dataclasses.asdict(self))

    def sim_overrides(self) -> dict:
        """The ``sim:`` config section that simulates this robot (servo lags, sensor noise, grip offset).

        The sensor's ``white_sd``, ``smooth_sd``, ``smooth_tau_s``, ``drift_sd`` (per axis, AXES
        order) and ``drift_tau_s`` are the noise model fitted to all still stretches (what a
        recognizer sees at rest, hand on the board or not), except Fz: its slow part there is
        mostly the person carrying a share of the weight, which the person model simulates
        itself, so Fz takes the fit to the unheld stretches. ``sensor.residual``: the unheld stretches'
        median on Fx, Fy. ``board.grip_offset_m``: the grip offset. ``sensor.vibration_*``: the motion
        vibration (:class:`MotionVibration`; its sd for the default spectrum at 100 Hz).
        """
        model = self.rest.model
        keys = ("white_sd", "smooth_sd", "smooth_tau_s", "drift_sd")
        sensor = {key: list(getattr(model, key)) for key in keys}
        if self.rest.unheld_model is not None:
            for key in keys:
                sensor[key][2] = getattr(self.rest.unheld_model, key)[2]
        sensor = {key: [_round(v) for v in values] for key, values in sensor.items()}
        if self.rest.unheld_median:
            sensor["residual"] = [_round(self.rest.unheld_median[i]) if axis in RESIDUAL_AXES else 0.0 for i, axis in enumerate(AXES)]
        if self.vibration is not None:
            spectrum = SensorConfig()  # the vibration's spectrum is not identified here (Results_SF.txt, see docs/calibration.md)
            sensor["vibration_sd"] = [_round(vibration_sd_from_excess(spectrum, self.vibration.excess[i])) for i in (0, 1)]
            sensor["vibration_speed_scale_m_s"] = _round(self.vibration.speed_scale_m_s)
            sensor["vibration_from_fx"] = [_round(v) for v in self.vibration.from_fx]
            sensor["vibration_from_fy"] = [_round(v) for v in self.vibration.from_fy]
        return {
            "servo": {
                "lag_s": _round(self.servo_xy.lag_s),
                "lag_yaw_s": _round(self.servo_yaw.lag_s),
                "dead_time_s": _round(self.servo_xy.latency_s),
                "dead_time_yaw_s": _round(self.servo_yaw.latency_s),
            },
            "sensor": {**sensor, "drift_tau_s": _round(model.drift_tau_s)},
            "board": {"grip_offset_m": _round(self.grip.offset_m)},
        }


def _round(value: float, digits: int = 4) -> float:
    return float(f"{value:.{digits}g}")


def _plain(value):
    """``value`` as JSON holds it: str keys, lists for tuples, None for a non-finite float, numpy scalars as Python ones."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value
