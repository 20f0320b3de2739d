"""The robot as it really behaved: servo lag and sensor noise identified from a real log.

The 2016 program set, every 10 ms, a SmartServo destination relative to the MEASURED pose,
displaced by the admittance velocity × dt (Table 2 law, eqs. 17–19, dead zone ±3 N on Fx, Fy);
the servo executed each step only partly. With the servo as a first-order lag ``lag`` the
realised part of each step is the fraction ``1 − exp(−dt/lag)``, so in the flange frame

    realised velocity(t) ≈ fraction · admittance velocity(t − latency)

where the admittance velocity is what the program computed from the calibrated forces it
measured. This module estimates, from frames (``frames.parquet``, 25 Hz, flange frame z up):

- the rest noise: sd of the calibrated wrench over still stretches (flange speed below a
  threshold for ≥ 1 s), split into a fast part (sd within 1-s windows) and a slow part (sd of
  the 1-s means, less the fast part's share); its tick-to-tick change and lag-1
  autocorrelation; and the sensor's noise model (white + smooth + drift per axis) fitted to the
  stretches' autocovariance, tick-to-tick change and window means (:class:`NoiseFit`);
- the grip's mounting offset: how far below the sensor's origin the board's axis lies, from the
  torque a force makes about the sensor (:class:`GripOffset`);
- the force–velocity relation: median |Fy| per bin of sideways flange speed, and median |Tz|
  per bin of yaw rate, each with a weighted straight line through the bins;
- the servo fraction (hence the lag) for x/y and for yaw: least squares of the measured
  flange-frame velocity on the admittance velocity recomputed from the measured forces, over
  the log's moving, gap-free stretches, with the latency picked from a small grid.

Signs: the fit finds the sign relating each force axis to its velocity (+1 when the frames
follow the contract's passive convention) and works with magnitudes elsewhere, so it does not
depend on how a recording's flange frame was turned into the contract's.

``simulate_check`` runs short MuJoCo simulations (pipeline.sim) with the identified values and
applies the same estimators; ``run`` writes the JSON and the comparison table.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import polars as pl
from scipy.ndimage import binary_dilation
from scipy.optimize import least_squares, minimize_scalar, nnls
from scipy.signal import lfilter

from pipeline.core.config import AXES
from pipeline.core.errors import TrialFormatError
from pipeline.sim.config import RobotConfig
from pipeline.sim.person import GRAVITY

if TYPE_CHECKING:
    from pipeline.io.sequences import SequenceSet

log = logging.getLogger(__name__)

REQUIRED_COLUMNS = ("trial_id", "tick", "t_s", *AXES, "x", "y", "yaw")
PREDICTION_PREFIX = "predicted_"
MODE_CODES = {"rotation": "rotation", "translation": "translation", "impedance": "impedance"}
RESIDUAL_AXES = ("fx", "fy")  # horizontal forces: a level board's weight does not reach them (Tz: see SensorConfig)
# Ticks to leave out of every estimator, by the frames' trial id (see windows_in_log)
LeaveOut = Mapping[str, np.ndarray]
# A window's observation is found at a tick when every feature agrees to this much: the Jahmm files print
# six decimals (rounding ≤ 5e-7); on the kuka2016 log every tolerance from 5e-7 to 1e-3 finds the same windows
WINDOW_TOLERANCE = 1e-5
# ... and the window is found when more than half of its observations are (the 25 Hz as-of resampling drops
# a log row when two fall within one tick: up to 9 of 25 on the kuka2016 log)
WINDOW_MIN_SHARE = 0.5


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
        for name in ("still_speed_m_s", "still_yaw_rate_rad_s", "still_min_s", "window_s", "reference_speed_m_s",
                     "reference_rate_rad_s", "fit_min_speed_m_s", "fit_min_rate_rad_s", "min_push_s"):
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
    axis, that follows the motion and not the force (pipeline/sim/config.py, SensorConfig).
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
            sensor["residual"] = [_round(self.rest.unheld_median[i]) if axis in RESIDUAL_AXES else 0.0
                                  for i, axis in enumerate(AXES)]
        if self.vibration is not None:
            from pipeline.sim.config import SensorConfig
            from pipeline.sim.sensor import vibration_sd_from_excess

            spectrum = SensorConfig()  # the vibration's spectrum is not identified here (Results_SF.txt, see SensorConfig)
            sensor["vibration_sd"] = [_round(vibration_sd_from_excess(spectrum, self.vibration.excess[i])) for i in (0, 1)]
            sensor["vibration_speed_scale_m_s"] = _round(self.vibration.speed_scale_m_s)
            sensor["vibration_from_fx"] = [_round(v) for v in self.vibration.from_fx]
            sensor["vibration_from_fy"] = [_round(v) for v in self.vibration.from_fy]
        return {
            "servo": {"lag_s": _round(self.servo_xy.lag_s), "lag_yaw_s": _round(self.servo_yaw.lag_s),
                      "dead_time_s": _round(self.servo_xy.latency_s),
                      "dead_time_yaw_s": _round(self.servo_yaw.latency_s)},
            "sensor": {**sensor, "drift_tau_s": _round(model.drift_tau_s)},
            "board": {"grip_offset_m": _round(self.grip.offset_m)},
        }


def _round(value: float, digits: int = 4) -> float:
    return float(f"{value:.{digits}g}")


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


# ----------------------------------------------------------------------------- windows cut from the log


@dataclass(frozen=True)
class WindowInLog:
    """A labelled window found in the log: ``first_tick`` … ``last_tick`` of trial ``trial_id`` carry its observations.

    ``n_observations``: how many of its observations were found there (the rest fell between two ticks of the
    25 Hz resampling).
    """

    window: str  # the window's trial id in the sequences file
    intent: str
    split: str
    trial_id: str
    first_tick: int
    last_tick: int
    n_observations: int


@dataclass(frozen=True)
class WindowsInLog:
    """Which labelled windows were cut from the log, and where (:func:`windows_in_log`)."""

    sequences: str  # the sequences file's name
    tolerance: float
    min_observations: int
    n_windows: dict[str, int]  # searched, by split
    found: tuple[WindowInLog, ...]

    def count(self, split: str) -> int:
        return sum(1 for w in self.found if w.split == split)

    def ticks(self, split: str = "test") -> dict[str, np.ndarray]:
        """The ticks that carry the windows of ``split``, by trial id (sorted, unique): each window's first to
        last tick, so also a tick that repeats one of its rows."""
        spans: dict[str, list[np.ndarray]] = {}
        for w in self.found:
            if w.split == split:
                spans.setdefault(w.trial_id, []).append(np.arange(w.first_tick, w.last_tick + 1))
        return {trial: np.unique(np.concatenate(parts)) for trial, parts in sorted(spans.items())}

    def to_dict(self) -> dict:
        return _plain(dataclasses.asdict(self))


def windows_in_log(frames: pl.DataFrame, sequences: SequenceSet, tolerance: float = WINDOW_TOLERANCE,
                   min_share: float = WINDOW_MIN_SHARE) -> WindowsInLog:
    """Find each labelled window of ``sequences`` in ``frames``: the ticks whose features (calibrated, the
    contract's frame, as in the windows) equal its observations.

    Per observation, every tick where each feature agrees within ``tolerance``; the ticks found for one
    window must lie within one window length of their median offset (tick − observation index), and the
    window counts as found when more than ``min_share`` of its observations were (a window cut from the
    log is 25 consecutive log rows; the resampling shows most of them). Deterministic, exact arithmetic on
    the stored values; a window found nowhere is simply not in the log.
    """
    _check_frames(frames)
    features = list(sequences.features)
    missing = [f for f in features if f not in frames.columns]
    if missing:
        raise TrialFormatError(sequences.source, "metadata.features",
                               f"expected features the frames have ({list(AXES)}), got {missing}")
    length = sequences.window
    need = int(math.floor(min_share * length)) + 1
    found: list[WindowInLog] = []
    ordered = frames.sort("trial_id", "tick")
    trial_ids = ordered["trial_id"].cast(pl.String).to_numpy()
    ticks = ordered["tick"].to_numpy()
    values = ordered.select(features).to_numpy().astype(np.float64)
    order = np.argsort(values[:, 0], kind="stable")
    key = values[order, 0]
    meta = sequences.frame
    for i, window in enumerate(sequences.arrays):
        pairs = []  # (observation index, row of the frames)
        for k, observation in enumerate(window):
            lo, hi = np.searchsorted(key, observation[0] - tolerance, "left"), np.searchsorted(key, observation[0] + tolerance, "right")
            rows = order[lo:hi]
            rows = np.sort(rows[np.all(np.abs(values[rows] - observation) <= tolerance, axis=1)])
            pairs += [(k, int(r)) for r in rows]
        if not pairs:
            continue
        offset = float(np.median([r - k for k, r in pairs]))
        kept = [(k, r) for k, r in pairs if abs(r - k - offset) <= length]
        rows = [r for _, r in kept]
        if len({k for k, _ in kept}) < need or len(set(trial_ids[rows])) != 1:
            continue
        found.append(WindowInLog(str(meta["trial_id"][i]), str(meta["intent"][i]), str(meta["split"][i]),
                                 str(trial_ids[rows[0]]), int(ticks[min(rows)]), int(ticks[max(rows)]),
                                 len({k for k, _ in kept})))
    n_windows = {split: int(n) for split, n in sorted(meta.group_by("split").len().iter_rows())}
    return WindowsInLog(Path(sequences.source).name, tolerance, need, n_windows, tuple(found))


# ----------------------------------------------------------------------------- per-trial kinematics


@dataclass
class _Trial:
    """One trial's arrays, ticks in order; velocities are central differences over ±1 tick."""

    trial_id: str
    t: np.ndarray
    wrench: np.ndarray  # (n, 6) calibrated
    yaw: np.ndarray  # unwrapped
    v_long: np.ndarray  # flange-frame x speed, m/s (NaN where not gap-free)
    v_lat: np.ndarray  # flange-frame y speed, m/s
    yaw_rate: np.ndarray  # rad/s
    fresh: np.ndarray  # bool: a new sample (not a repeat of the previous tick)
    gap: np.ndarray  # bool: inside or bordering a gap
    settled: np.ndarray  # bool: gap-free with settle time since the last gap
    predictions: dict[str, np.ndarray]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of each run of True."""
    padded = np.r_[False, mask, False].astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2], edges[1::2]))


def _dilate(mask: np.ndarray, ticks: int) -> np.ndarray:
    """``mask`` widened by ``ticks`` on each side, same length (also for a piece shorter than the widening:
    the log cut around test-split windows leaves such pieces)."""
    if ticks <= 0 or not mask.any():
        return mask.copy()
    return binary_dilation(mask, structure=np.ones(2 * ticks + 1, dtype=bool))


def _check_frames(frames: pl.DataFrame) -> None:
    missing = [c for c in REQUIRED_COLUMNS if c not in frames.columns]
    if missing:
        raise TrialFormatError("frames", ",".join(missing), f"required columns missing (expected {list(REQUIRED_COLUMNS)})")
    if frames.height == 0:
        raise ValueError("frames must not be empty (got 0 rows)")


def _trials(frames: pl.DataFrame, cfg: IdentifyConfig, leave_out: LeaveOut | None = None) -> list[_Trial]:
    """Each trial's arrays; with ``leave_out`` (ticks by trial id) those ticks are dropped and the trial is cut
    there into segments (``<trial_id>#1``, ``#2``, …), each of which starts as after a gap: no estimator sees
    a left-out tick, nor a difference, a filter state or a stretch across one."""
    out = []
    prediction_columns = [c for c in frames.columns if c.startswith(PREDICTION_PREFIX)]
    for (trial_id,), part in frames.sort("trial_id", "tick").group_by(["trial_id"], maintain_order=True):
        ticks = (leave_out or {}).get(str(trial_id))
        if ticks is None or not len(ticks):
            out.append(_trial(part, str(trial_id), cfg, prediction_columns))
            continue
        dropped = part["tick"].is_in(np.asarray(ticks).tolist()).to_numpy()
        for j, (a, b) in enumerate(_runs(~dropped)):
            out.append(_trial(part[int(a):int(b)], f"{trial_id}#{j + 1}", cfg, prediction_columns, after_cut=a > 0))
    return out


def _trial(part: pl.DataFrame, trial_id: str, cfg: IdentifyConfig, prediction_columns: list[str],
           after_cut: bool = False) -> _Trial:
    """One trial's (or segment's) arrays; ``after_cut``: it starts right after left-out ticks, as after a gap."""
    t = part["t_s"].to_numpy().astype(np.float64)
    wrench = part.select(AXES).to_numpy().astype(np.float64)
    x, y = part["x"].to_numpy().astype(np.float64), part["y"].to_numpy().astype(np.float64)
    yaw = np.unwrap(part["yaw"].to_numpy().astype(np.float64))
    n = len(t)
    values = np.column_stack([wrench, x, y, yaw])
    fresh = np.r_[True, (np.diff(values, axis=0) != 0).any(axis=1)]
    gap = np.zeros(n, dtype=bool)
    for a, b in _runs(~fresh):
        if b - a >= cfg.gap_min_held_ticks:
            gap[max(a - 1, 0):min(b + 1, n)] = True  # the last fresh sample was held too
    # ticks since the last gap tick (large before the first gap; a cut is a gap just before the segment)
    last_gap = np.where(gap, np.arange(n), -1 if after_cut else -10**9)
    last_gap = np.maximum.accumulate(last_gap)
    tick_s = float(np.median(np.diff(t))) if n > 1 else 0.04
    settled = (np.arange(n) - last_gap) * tick_s >= cfg.settle_after_gap_s
    v_long, v_lat, rate = _velocities(t, x, y, yaw, gap)
    predictions = {c[len(PREDICTION_PREFIX):]: part[c].cast(pl.String).to_numpy() for c in prediction_columns}
    return _Trial(trial_id, t, wrench, yaw, v_long, v_lat, rate, fresh, gap, settled, predictions)


def _velocities(t, x, y, yaw, gap) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flange-frame x and y speeds (m/s) and yaw rate (rad/s), central differences; NaN at gaps."""
    n = len(t)
    v_long, v_lat, rate = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    if n >= 3:
        span = t[2:] - t[:-2]
        vx = (x[2:] - x[:-2]) / span
        vy = (y[2:] - y[:-2]) / span
        c, s = np.cos(yaw[1:-1]), np.sin(yaw[1:-1])
        ok = ~(gap[:-2] | gap[1:-1] | gap[2:])
        v_long[1:-1] = np.where(ok, c * vx + s * vy, np.nan)
        v_lat[1:-1] = np.where(ok, -s * vx + c * vy, np.nan)
        rate[1:-1] = np.where(ok, (yaw[2:] - yaw[:-2]) / span, np.nan)
    return v_long, v_lat, rate


def _tick_s(trials: list[_Trial]) -> float:
    steps = np.concatenate([np.diff(tr.t) for tr in trials if len(tr.t) > 1] or [np.array([0.04])])
    return float(np.median(steps))


# ----------------------------------------------------------------------------- (a) rest noise


def rest_noise(frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(), still_only: bool = True,
               leave_out: LeaveOut | None = None) -> RestNoise:
    """Rest noise over still stretches (see :class:`RestNoise`). ``frames``: the frames contract.

    ``still_only=False`` takes every gap-free tick instead (each trial one stretch): for runs
    known to be at rest, such as a simulation with nobody at the board. ``leave_out``: ticks no
    estimator sees (:func:`_trials`), here and in every estimator below.
    """
    _check_frames(frames)
    return _rest_noise(_trials(frames, cfg, leave_out), cfg, still_only)


def _rest_noise(trials: list[_Trial], cfg: IdentifyConfig, still_only: bool = True, fit: bool = True) -> RestNoise:
    tick_s = _tick_s(trials)
    min_ticks = max(2, int(round(cfg.still_min_s / tick_s)))
    window = max(2, int(round(cfg.window_s / tick_s)))
    samples, windows, stretch_s = [], [], []
    unheld_windows = []
    stretches, unheld_stretches = [], []  # (values on the tick grid, fresh mask)
    fz_parts: dict[bool, list[np.ndarray]] = {False: [], True: []}  # still Fz, hand on the board / let go
    unheld_samples = []
    for tr in trials:
        speed = np.hypot(tr.v_long, tr.v_lat)
        still = (speed < cfg.still_speed_m_s) & (np.abs(tr.yaw_rate) < cfg.still_yaw_rate_rad_s)  # NaN → False
        if not still_only:
            still = ~tr.gap
        for a, b in _runs(still):
            if b - a < min_ticks:
                continue
            stretch_s.append((b - a) * tick_s)
            keep = tr.fresh[a:b]  # a held tick repeats a sample: not a new observation
            values = tr.wrench[a:b][keep]
            samples.append(values)
            unheld = np.median(np.abs(values[:, 2])) >= cfg.unheld_min_abs_fz_n
            fz_parts[bool(unheld)].append(values[:, 2])
            stretches.append((tr.wrench[a:b], keep))
            if unheld:
                unheld_stretches.append(stretches[-1])
                unheld_samples.append(values)
            for w0 in range(0, len(values) - window + 1, window):
                chunk = values[w0:w0 + window]
                windows.append(chunk)
                if unheld:
                    unheld_windows.append(chunk)
    if not windows:
        raise ValueError(f"frames have no still stretch of >= {cfg.still_min_s} s (speed < {cfg.still_speed_m_s} m/s)")
    pooled = np.vstack(samples)
    fast, slow = _split(windows)
    if unheld_windows:
        unheld_fast, unheld_slow = _split(unheld_windows)
        unheld_n = sum(len(w) for w in unheld_windows)
    else:
        unheld_fast = unheld_slow = (math.nan,) * len(AXES)
        unheld_n = 0
    moments = _Moments(stretches, cfg.noise_lags, window)
    measured = [moments.measured(i) for i in range(len(AXES))]
    model = unheld_model = None
    if fit:
        model = _fit_noise(moments, tick_s, cfg)
        if unheld_windows:
            unheld_model = _fit_noise(_Moments(unheld_stretches, cfg.noise_lags, window), tick_s, cfg,
                                      drift_taus_s=(model.drift_tau_s,))
    held_fz = float(np.median(np.concatenate(fz_parts[False]))) if fz_parts[False] else math.nan
    unheld_fz = float(np.median(np.concatenate(fz_parts[True]))) if fz_parts[True] else math.nan
    unheld_median = tuple(float(v) for v in np.median(np.vstack(unheld_samples), axis=0)) if unheld_samples else ()
    return RestNoise(
        n_ticks=len(pooled), n_stretches=len(samples), n_windows=len(windows),
        stretch_s=tuple(round(s, 3) for s in stretch_s),
        total_sd=tuple(float(v) for v in pooled.std(axis=0, ddof=1)),
        fast_sd=fast, slow_sd=slow, unheld_n_ticks=unheld_n, unheld_fast_sd=unheld_fast, unheld_slow_sd=unheld_slow,
        step_sd=tuple(math.sqrt(m[1]) for m in measured), lag1=tuple(float(m[0][1] / m[0][0]) for m in measured),
        model=model, unheld_model=unheld_model, held_fz_n=held_fz, unheld_fz_n=unheld_fz,
        unheld_median=unheld_median)


def _split(windows: list[np.ndarray]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Fast sd (pooled within-window) and slow sd (of the window means, less the fast share)."""
    stack = np.stack(windows)  # (n_windows, window, 6)
    n = stack.shape[1]
    fast_var = stack.var(axis=1, ddof=1).mean(axis=0)
    means = stack.mean(axis=1)
    mean_var = means.var(axis=0, ddof=1) if len(means) > 1 else np.zeros(stack.shape[2])
    slow_var = np.maximum(mean_var - fast_var / n, 0.0)
    return tuple(float(v) for v in np.sqrt(fast_var)), tuple(float(v) for v in np.sqrt(slow_var))


class _Moments:
    """Rest statistics of still stretches, and their expectation for a noise component.

    ``stretches``: (values (n, 6) on the tick grid, fresh mask (n,)); a held tick is a missing
    sample. Statistics per axis: the autocovariance at lags 0…``lags`` about each stretch's mean
    (pairs of fresh ticks, pooled), the tick-to-tick change's mean square (pairs of consecutive
    fresh ticks) and the variance of the window means (windows of ``window`` fresh samples, as
    :func:`_split` takes them).
    """

    def __init__(self, stretches: list[tuple[np.ndarray, np.ndarray]], lags: int, window: int):
        self.lags = lags
        self.parts = []
        for values, fresh in stretches:
            where = np.flatnonzero(fresh)
            pairs = []
            for k in range(lags + 1):  # indices into the fresh samples of the pairs k ticks apart
                first = where[where + k < len(fresh)]
                first = first[fresh[first + k]]
                pairs.append((np.searchsorted(where, first), np.searchsorted(where, first + k)))
            n_win = len(where) // window
            blocks = np.arange(n_win * window).reshape(n_win, window)
            self.parts.append((values[fresh], np.abs(where[:, None] - where[None, :]), pairs, blocks))
        self.max_lag = max(int(part[1].max(initial=0)) for part in self.parts)
        self.n_pairs = np.array([sum(len(part[2][k][0]) for part in self.parts) for k in range(lags + 1)], float)
        self.n_windows = sum(len(part[3]) for part in self.parts)

    def measured(self, axis: int) -> tuple[np.ndarray, float, float]:
        """(autocovariance per lag, mean square tick-to-tick change, variance of window means)."""
        acov = np.zeros(self.lags + 1)
        steps, means = [], []
        for values, _, pairs, blocks in self.parts:
            x = values[:, axis] - values[:, axis].mean()
            for k, (a, b) in enumerate(pairs):
                acov[k] += np.dot(x[a], x[b])
            a, b = pairs[1]
            steps.append(x[b] - x[a])
            means.append(values[blocks, axis].mean(axis=1))
        steps, means = np.concatenate(steps), np.concatenate(means)
        mean_var = float(np.var(means, ddof=1)) if len(means) > 1 else math.nan
        return acov / self.n_pairs, float(np.mean(steps * steps)), mean_var

    def expected(self, rho: np.ndarray) -> np.ndarray:
        """The three statistics' expectation (stacked: lags…, step, window means) for a unit-variance
        component with autocorrelation ``rho`` per tick lag; stretches are independent."""
        acov = np.zeros(self.lags + 1)
        var_sum = cov_sum = 0.0
        for _, distance, pairs, blocks in self.parts:
            gram = rho[distance]
            to_mean = gram.mean(axis=1)  # cov(x_t, stretch mean)
            of_mean = to_mean.mean()  # var(stretch mean)
            for k, (a, b) in enumerate(pairs):
                acov[k] += len(a) * (rho[k] + of_mean) - to_mean[a].sum() - to_mean[b].sum()
            if len(blocks):
                block = gram[blocks[:, :, None, None], blocks[None, None, :, :]].mean(axis=(1, 3))
                var_sum += float(np.trace(block))
                cov_sum += float(block.sum())
        n = self.n_windows
        mean_var = (var_sum - cov_sum / n) / (n - 1) if n > 1 else math.nan
        return np.r_[acov / self.n_pairs, 2 * (rho[0] - rho[1]), mean_var]


def smooth_autocorrelation(lag_s: np.ndarray, tau_s: float) -> np.ndarray:
    """Autocorrelation of white noise through a critically damped second-order low-pass."""
    t = np.abs(lag_s) / tau_s
    return (1 + t) * np.exp(-t)


def _fit_noise(moments: _Moments, tick_s: float, cfg: IdentifyConfig,
               drift_taus_s: tuple[float, ...] | None = None) -> NoiseFit:
    """Least-squares fit of :class:`NoiseFit` to ``moments`` (see there)."""
    lag_s = np.arange(moments.max_lag + 2) * tick_s  # rho[1] is needed even for 1-tick stretches
    white = moments.expected((lag_s == 0).astype(float))
    drift_taus_s = drift_taus_s or cfg.drift_taus_s
    drifts = {tau: moments.expected(np.exp(-lag_s / tau)) for tau in drift_taus_s}
    lo, hi = (math.log(v) for v in cfg.smooth_tau_bounds_s)
    grid = np.linspace(lo, hi, 40)
    smooth_cache: dict[float, np.ndarray] = {}

    def smooth(log_tau: float) -> np.ndarray:
        if log_tau not in smooth_cache:
            smooth_cache[log_tau] = moments.expected(smooth_autocorrelation(lag_s, math.exp(log_tau)))
        return smooth_cache[log_tau]

    data = [moments.measured(i) for i in range(len(AXES))]
    weight = math.sqrt(moments.lags + 1)  # the change and the means count as much as all the lags

    def solve(axis: int, log_tau: float, drift: np.ndarray) -> tuple[np.ndarray, float]:
        acov, step, mean_var = data[axis]
        lags = moments.lags + 1
        rows = [acov[0]] * lags + [step / weight]
        target = np.r_[acov, step]
        columns = [white, smooth(log_tau), drift]
        if moments.n_windows > 1 and mean_var > 0:  # the window means: what sees the drift
            rows.append(mean_var / weight)
            target = np.r_[target, mean_var]
        else:
            columns = [c[:-1] for c in columns]
        scale = np.asarray(rows)
        scale = np.where(scale > 0, scale, 1.0)  # a silent axis (a test's zero noise)
        design = np.column_stack(columns) / scale[:, None]
        variances, residual = nnls(design, target / scale)
        return variances, residual / float(np.linalg.norm(target / scale))

    def best(axis: int, drift: np.ndarray, refine: bool) -> tuple[float, np.ndarray, float]:
        residuals = [solve(axis, g, drift)[1] for g in grid]
        j = int(np.argmin(residuals))
        log_tau = float(grid[j])
        if refine:
            bounds = (float(grid[max(j - 1, 0)]), float(grid[min(j + 1, len(grid) - 1)]))
            log_tau = float(minimize_scalar(lambda g: solve(axis, g, drift)[1], bounds=bounds, method="bounded",
                                            options={"xatol": 1e-3}).x)
        variances, residual = solve(axis, log_tau, drift)
        return log_tau, variances, residual

    fitted_axes = [i for i in range(len(AXES)) if AXES[i] != "fz"] if len(drift_taus_s) > 1 else range(len(AXES))
    by_tau = {tau: sum(best(i, drifts[tau], False)[2] ** 2 for i in fitted_axes) for tau in drift_taus_s}
    drift_tau = min(by_tau, key=by_tau.get)
    fits = [best(i, drifts[drift_tau], True) for i in range(len(AXES))]
    sd = np.sqrt(np.array([f[1] for f in fits]))
    return NoiseFit(
        lags=moments.lags, drift_tau_s=float(drift_tau), white_sd=tuple(float(v) for v in sd[:, 0]),
        smooth_sd=tuple(float(v) for v in sd[:, 1]), smooth_tau_s=tuple(math.exp(f[0]) for f in fits),
        drift_sd=tuple(float(v) for v in sd[:, 2]), relative_residual=tuple(float(f[2]) for f in fits),
        residual_by_drift_tau={f"{tau:g}": math.sqrt(v) for tau, v in by_tau.items()})


# ----------------------------------------------------------------------------- (a'') grip offset


def _robust_line(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Slope and R² of a soft-L1 line y ≈ c + slope·x (scale from the OLS residuals' MAD)."""
    design = np.column_stack([np.ones(len(x)), x])
    start, *_ = np.linalg.lstsq(design, y, rcond=None)
    residual = y - design @ start
    scale = 1.4826 * float(np.median(np.abs(residual - np.median(residual)))) or 1.0
    coef = least_squares(lambda c: design @ c - y, start, loss="soft_l1", f_scale=scale).x
    r2 = 1.0 - float(np.var(y - design @ coef)) / float(np.var(y)) if np.var(y) > 0 else math.nan
    return float(coef[1]), r2


def grip_offset(frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(),
                leave_out: LeaveOut | None = None) -> GripOffset:
    """The grip's mounting offset below the sensor (see :class:`GripOffset`)."""
    _check_frames(frames)
    return _grip_offset(_trials(frames, cfg, leave_out), cfg)


def _grip_offset(trials: list[_Trial], cfg: IdentifyConfig) -> GripOffset:
    wrench = np.vstack([tr.wrench[tr.fresh & ~tr.gap] for tr in trials])
    fx, fy, tx, ty = wrench[:, 0], wrench[:, 1], wrench[:, 3], wrench[:, 4]
    side, along = np.abs(fy) >= cfg.offset_min_abs_force_n, np.abs(fx) >= cfg.offset_min_abs_force_n
    if side.sum() < 10 or along.sum() < 10:
        raise ValueError(f"frames have too few ticks with |Fx| or |Fy| >= {cfg.offset_min_abs_force_n} N "
                         f"for the grip offset (got {int(along.sum())}, {int(side.sum())}; expected >= 10)")
    slope_tx, r2_tx = _robust_line(fy[side], tx[side])
    slope_ty, r2_ty = _robust_line(fx[along], ty[along])
    return GripOffset(int(side.sum()), int(along.sum()), slope_tx, -slope_ty, r2_tx, r2_ty, slope_tx)


# ----------------------------------------------------------------------------- (b) force–velocity


def sideways_relation(frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(),
                      leave_out: LeaveOut | None = None) -> BinnedRelation:
    """|Fy| (N) against sideways flange speed (m/s) over sideways translation stretches."""
    _check_frames(frames)
    return _sideways(_trials(frames, cfg, leave_out), cfg)


def yaw_relation(frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(),
                 leave_out: LeaveOut | None = None) -> BinnedRelation:
    """|Tz| (N·m) against yaw rate (rad/s) over rotating stretches."""
    _check_frames(frames)
    return _yaw(_trials(frames, cfg, leave_out), cfg)


def _sideways(trials: list[_Trial], cfg: IdentifyConfig) -> BinnedRelation:
    rates, efforts = [], []
    for tr in trials:
        lat = np.abs(tr.v_lat)
        ok = np.isfinite(lat) & (np.abs(tr.v_long) <= cfg.sideways_max_long_ratio * lat)
        if cfg.sideways_max_yaw_rate_rad_s is not None:
            ok &= np.abs(tr.yaw_rate) < cfg.sideways_max_yaw_rate_rad_s
        rates.append(lat[ok])
        efforts.append(np.abs(tr.wrench[ok, 1]))
    return _binned(np.concatenate(rates), np.concatenate(efforts), cfg.speed_bins_m_s, cfg.reference_speed_m_s,
                   "m/s", "N", cfg.min_bin_ticks)


def _sideways_model(trials: list[_Trial], cfg: IdentifyConfig, fit: LagFit, latency_s: float) -> BinnedRelation:
    """The sideways relation with the measured forces but the velocity the fitted command
    structure gives them (``fraction`` · admittance velocity, delayed by ``latency_s``): what the
    simulator's robot would show under this log's person (diagnostic of the binned estimator)."""
    r = cfg.robot
    tick_s = _tick_s(trials)
    control_dt = 1.0 / r.control_hz
    steps = max(1, int(round(tick_s / control_dt)))
    lag_ticks = int(round(latency_s / tick_s))
    rates, efforts = [], []
    for tr in trials:
        vx = _shift(_model_velocity(admittance_velocity(tr.wrench[:, 0], r.m_x, r.b_x, r.dead_zone_n, steps,
                                                        control_dt), steps), lag_ticks) * fit.fraction
        vy = _shift(_model_velocity(admittance_velocity(tr.wrench[:, 1], r.m_y, r.b_y, r.dead_zone_n, steps,
                                                        control_dt), steps), lag_ticks) * fit.fraction
        lat = np.abs(vy)
        ok = np.isfinite(lat) & np.isfinite(tr.v_lat) & tr.settled & (np.abs(vx) <= cfg.sideways_max_long_ratio * lat)
        rates.append(lat[ok])
        efforts.append(np.abs(tr.wrench[ok, 1]))
    return _binned(np.concatenate(rates), np.concatenate(efforts), cfg.speed_bins_m_s, cfg.reference_speed_m_s,
                   "m/s", "N", cfg.min_bin_ticks)


def _pushes(trials: list[_Trial], cfg: IdentifyConfig) -> Pushes:
    tick_s = _tick_s(trials)
    durations, speeds, forces = [], [], []
    for tr in trials:
        lat = np.abs(tr.v_lat)
        for a, b in _runs(np.isfinite(lat) & (lat >= cfg.fit_min_speed_m_s)):
            if (b - a) * tick_s >= cfg.min_push_s:
                durations.append((b - a) * tick_s)
                speeds.append(float(lat[a:b].max()))
                forces.append(float(np.abs(tr.wrench[a:b, 1]).max()))

    def median(values):
        return float(np.median(values)) if values else None

    return Pushes(len(durations), median(durations), median(speeds), median(forces))


def _yaw(trials: list[_Trial], cfg: IdentifyConfig) -> BinnedRelation:
    rates, efforts = [], []
    for tr in trials:
        rate = np.abs(tr.yaw_rate)
        ok = np.isfinite(rate)
        rates.append(rate[ok])
        efforts.append(np.abs(tr.wrench[ok, 5]))
    return _binned(np.concatenate(rates), np.concatenate(efforts), cfg.rate_bins_rad_s, cfg.reference_rate_rad_s,
                   "rad/s", "N·m", cfg.min_bin_ticks)


def _binned(rate, effort, edges, reference, rate_unit, effort_unit, min_ticks) -> BinnedRelation:
    counts, medians, centres = [], [], []
    for lo, hi in zip(edges, edges[1:]):
        sel = (rate >= lo) & (rate < hi)
        counts.append(int(sel.sum()))
        medians.append(float(np.median(effort[sel])) if sel.any() else None)
        centres.append(float(np.median(rate[sel])) if sel.any() else None)
    use = [i for i, n in enumerate(counts) if n >= min_ticks]
    intercept = slope = at_ref = None
    if len(use) >= 2:
        xs = np.array([centres[i] for i in use])
        ys = np.array([medians[i] for i in use])
        ws = np.array([counts[i] for i in use], dtype=float)
        slope, intercept = (float(v) for v in np.polyfit(xs, ys, 1, w=np.sqrt(ws)))
        at_ref = intercept + slope * reference
    elif len(use) == 1:
        log.warning("only one bin with >= %d ticks: no line through the %s relation", min_ticks, effort_unit)
    return BinnedRelation(rate_unit, effort_unit, tuple(float(e) for e in edges), tuple(counts), tuple(medians),
                          int(sum(counts)), intercept, slope, float(reference), at_ref)


# ----------------------------------------------------------------------------- (c) servo lag


def admittance_velocity(force: np.ndarray, mass: float, damping: float, dead_zone: float, steps_per_tick: int,
                        control_dt: float) -> np.ndarray:
    """Admittance velocity after each control step, shape (n_ticks · steps_per_tick,).

    ``force`` shape (n_ticks,): the calibrated force (N) or torque (N·m) of each tick, held for
    the tick's control steps (the program read the latest sample). Euler as in eqs. 17–19:
    v ← v + (F − b·v)/m · dt, after the dead zone ±``dead_zone`` (0: none); starts at rest.
    """
    f = np.asarray(force, dtype=np.float64)
    if dead_zone > 0:
        f = np.where(f > dead_zone, f - dead_zone, np.where(f < -dead_zone, f + dead_zone, 0.0))
    u = np.repeat(f, steps_per_tick)
    decay = 1.0 - damping * control_dt / mass
    return lfilter([control_dt / mass], [1.0, -decay], u)


def _model_velocity(step_velocity: np.ndarray, steps_per_tick: int) -> np.ndarray:
    """Mean commanded velocity over ticks k−1 and k (what moves the pose from tick k−1 to k+1)."""
    per_tick = step_velocity.reshape(-1, steps_per_tick).mean(axis=1)
    out = np.full(len(per_tick), np.nan)
    out[1:] = 0.5 * (per_tick[1:] + per_tick[:-1])
    return out


def _shift(values: np.ndarray, ticks: int) -> np.ndarray:
    if ticks == 0:
        return values
    out = np.full_like(values, np.nan)
    out[ticks:] = values[:-ticks]
    return out


def _mode_masks(modes: np.ndarray | None, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Multipliers for Fy and Tz per tick: rotation mode zeroes Fy, translation mode Tz (section 3.2)."""
    if modes is None:
        return np.ones(n), np.ones(n)
    return (modes != "rotation").astype(float), (modes != "translation").astype(float)


def _fit_axes(trials: list[_Trial], cfg: IdentifyConfig, kind: str, modes_from: str | None = None):
    """Measured and model velocities stacked over the fit's ticks, one column set per axis and latency."""
    r = cfg.robot
    tick_s = _tick_s(trials)
    control_dt = 1.0 / r.control_hz
    steps = max(1, int(round(tick_s / control_dt)))
    margin = int(round(cfg.fit_margin_s / tick_s))
    lat_ticks = [int(round(s / tick_s)) for s in cfg.latencies_s]
    measured = {}  # axis -> list of arrays
    model = {}  # (axis, latency index) -> list of arrays
    axes = ("x", "y") if kind == "xy" else ("yaw",)
    for tr in trials:
        n = len(tr.t)
        modes = tr.predictions.get(modes_from) if modes_from else None
        fy_on, tz_on = _mode_masks(modes, n)
        if kind == "xy":
            moving = np.hypot(tr.v_long, tr.v_lat) >= cfg.fit_min_speed_m_s
            commanded = {
                "x": admittance_velocity(tr.wrench[:, 0], r.m_x, r.b_x, r.dead_zone_n, steps, control_dt),
                "y": admittance_velocity(tr.wrench[:, 1] * fy_on, r.m_y, r.b_y, r.dead_zone_n, steps, control_dt),
            }
            meas = {"x": tr.v_long, "y": tr.v_lat}
        else:
            moving = np.abs(tr.yaw_rate) >= cfg.fit_min_rate_rad_s
            commanded = {"yaw": admittance_velocity(tr.wrench[:, 5] * tz_on, r.i_z, r.c_z, 0.0, steps, control_dt)}
            meas = {"yaw": tr.yaw_rate}
        use = _dilate(moving & np.isfinite(tr.v_lat), margin) & tr.settled & np.isfinite(tr.v_lat)
        for axis in axes:
            tick_model = _model_velocity(commanded[axis], steps)
            shifted = [_shift(tick_model, L) for L in lat_ticks]
            ok = use & np.all([np.isfinite(s) for s in shifted], axis=0)
            measured.setdefault(axis, []).append(meas[axis][ok])
            for j, s in enumerate(shifted):
                model.setdefault((axis, j), []).append(s[ok])
    measured = {a: np.concatenate(v) for a, v in measured.items()}
    model = {k: np.concatenate(v) for k, v in model.items()}
    return axes, measured, model, control_dt


def _lsq(measured: np.ndarray, model: np.ndarray) -> tuple[float, float, float]:
    """Gain through the origin, R² and residual sd of measured ≈ gain · model."""
    denominator = float(np.dot(model, model))
    gain = float(np.dot(measured, model)) / denominator if denominator > 0 else math.nan
    residual = measured - gain * model
    total = float(np.sum((measured - measured.mean()) ** 2))
    r2 = 1.0 - float(np.dot(residual, residual)) / total if total > 0 else math.nan
    sd = float(np.std(residual, ddof=1)) if len(residual) > 1 else math.nan
    return gain, r2, sd


def _lag(fraction: float, control_dt: float) -> float:
    if not 0 < fraction < 1:
        return math.nan
    return -control_dt / math.log1p(-fraction)


def servo_fit(frames: pl.DataFrame, kind: str, cfg: IdentifyConfig = IdentifyConfig(),
              leave_out: LeaveOut | None = None) -> LagFit:
    """Fit the servo fraction for ``kind`` = ``"xy"`` (one lag for x and y) or ``"yaw"``."""
    _check_frames(frames)
    if kind not in ("xy", "yaw"):
        raise ValueError(f"kind must be 'xy' or 'yaw' (got {kind!r})")
    return _servo_fit(_trials(frames, cfg, leave_out), kind, cfg)


def _servo_fit(trials: list[_Trial], kind: str, cfg: IdentifyConfig) -> LagFit:
    axes, measured, model, control_dt = _fit_axes(trials, cfg, kind)
    n = len(next(iter(measured.values())))
    if n < 25:
        raise ValueError(f"frames have too few moving gap-free ticks for the {kind} servo fit (got {n}, expected >= 25)")
    n_lat = len(cfg.latencies_s)
    # The sign of each axis from its own fit at latency 0 (a frame turned by pi flips y and yaw).
    signs = tuple(1 if _lsq(measured[a], model[(a, 0)])[0] >= 0 else -1 for a in axes)

    def stacked(j, models=model):
        meas = np.concatenate([measured[a] for a in axes])
        mod = np.concatenate([s * models[(a, j)] for a, s in zip(axes, signs)])
        return meas, mod

    fits = [_lsq(*stacked(j)) for j in range(n_lat)]
    best = int(np.nanargmax([f[1] for f in fits]))
    fraction, r2, sd = fits[best]
    zero = cfg.latencies_s.index(min(cfg.latencies_s))
    hypotheses = {"impedance": r2}
    names = sorted({name for tr in trials for name in tr.predictions})
    for name in names:
        _, meas_h, model_h, _ = _fit_axes(trials, cfg, kind, modes_from=name)
        m = np.concatenate([meas_h[a] for a in axes])
        p = np.concatenate([s * model_h[(a, best)] for a, s in zip(axes, signs)])
        hypotheses[f"mode_from_{PREDICTION_PREFIX}{name}"] = _lsq(m, p)[1]
    return LagFit(
        axes=axes, n_ticks=int(n * len(axes)), fraction=fraction, lag_s=_lag(fraction, control_dt),
        latency_s=float(cfg.latencies_s[best]), signs=signs, r2=r2, residual_sd=sd,
        fraction_zero_latency=fits[zero][0], lag_zero_latency_s=_lag(fits[zero][0], control_dt),
        r2_zero_latency=fits[zero][1], r2_by_latency=tuple(f[1] for f in fits), mode_hypotheses=hypotheses)


def motion_vibration(frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(),
                     leave_out: LeaveOut | None = None) -> MotionVibration | None:
    """:class:`MotionVibration` of ``frames`` (None when too few moving ticks)."""
    _check_frames(frames)
    return _motion_vibration(_trials(frames, cfg, leave_out))


def _motion_vibration(trials: list[_Trial]) -> MotionVibration | None:
    rough, speed, rate = [], [], []
    for tr in trials:
        if len(tr.t) < 3:
            continue
        ok = tr.fresh[:-2] & tr.fresh[1:-1] & tr.fresh[2:] & ~(tr.gap[:-2] | tr.gap[1:-1] | tr.gap[2:])
        ok &= np.isfinite(tr.v_long[1:-1]) & np.isfinite(tr.yaw_rate[1:-1])
        w = tr.wrench
        rough.append((w[1:-1] - 0.5 * (w[:-2] + w[2:]))[ok])
        speed.append(np.hypot(tr.v_long[1:-1], tr.v_lat[1:-1])[ok])
        rate.append(np.abs(tr.yaw_rate[1:-1])[ok])
    if not rough:
        return None
    r, v, om = np.concatenate(rough), np.concatenate(speed), np.concatenate(rate)
    still, moving = (v < 0.003) & (om < 0.005), v > 0.05
    if still.sum() < 50 or moving.sum() < 50:
        return None
    still_var = r[still].var(axis=0)
    y = r[:, :2] ** 2 / still_var[:2]  # Fx and Fy, each in units of its still variance

    def design(v0: float) -> np.ndarray:
        g2 = (1.0 - np.exp(-v / v0)) ** 2
        return np.column_stack([np.ones_like(g2), g2])

    costs = []
    for v0 in np.geomspace(0.002, 0.1, 61):
        d = design(v0)
        coef, *_ = np.linalg.lstsq(d, y, rcond=None)
        costs.append((float(((d @ coef - y) ** 2).sum()), float(v0)))
    v0 = min(costs)[1]
    d = design(v0)
    coef, *_ = np.linalg.lstsq(d, r**2, rcond=None)
    yaw_scales = (0.005, 0.01, 0.02, 0.05, 0.1)
    yaw_excess = []
    for w0 in yaw_scales:
        dw = np.column_stack([d, (1.0 - np.exp(-om / w0)) ** 2])
        cw, *_ = np.linalg.lstsq(dw, r[:, :2] ** 2, rcond=None)
        yaw_excess.append((float(cw[2, 0]), float(cw[2, 1])))
    m = moving
    sources = np.column_stack([r[m, 0], r[m, 1], np.ones(int(m.sum()))])
    slopes, *_ = np.linalg.lstsq(sources, r[m], rcond=None)
    from_fx, from_fy = slopes[0].copy(), slopes[1].copy()
    from_fx[:2], from_fy[:2] = (1.0, 0.0), (0.0, 1.0)
    return MotionVibration(
        n_ticks=int(len(r)), n_moving_ticks=int(m.sum()),
        still_sd=tuple(float(x) for x in np.sqrt(still_var)), moving_sd=tuple(float(x) for x in r[m].std(axis=0)),
        speed_scale_m_s=v0, excess=tuple(float(x) for x in np.maximum(coef[1], 0.0)),
        yaw_scales_rad_s=yaw_scales, yaw_excess=tuple(yaw_excess),
        from_fx=tuple(float(x) for x in from_fx), from_fy=tuple(float(x) for x in from_fy),
        xy_corr=float(np.corrcoef(r[m, 0], r[m, 1])[0, 1]))


# ----------------------------------------------------------------------------- identify


def identify(frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(),
             leave_out: LeaveOut | None = None) -> RobotIdentification:
    """Rest noise, force–velocity relations and servo lags of the robot in ``frames``.

    Parameters
    ----------
    frames : polars.DataFrame
        The frames contract (DESIGN.md): ``trial_id, tick, t_s``, calibrated ``fx..tz`` (N, N·m,
        flange frame) and the flange pose ``x, y`` (m), ``yaw`` (rad) in the base frame, at a
        fixed tick (25 Hz). Optional ``predicted_*`` columns are tried as the robot's mode.
    cfg : IdentifyConfig
    leave_out : mapping of trial id to ticks, optional
        Ticks no estimator sees: the trial is cut there (:func:`_trials`), e.g. the log rows that
        lie in windows of a held-out test split (:func:`windows_in_log`).

    Returns
    -------
    RobotIdentification
    """
    _check_frames(frames)
    trials = _trials(frames, cfg, leave_out)
    servo_xy = _servo_fit(trials, "xy", cfg)
    return RobotIdentification(
        n_ticks=int(frames.height),
        tick_s=_tick_s(trials),
        rest=_rest_noise(trials, cfg),
        sideways=_sideways(trials, cfg),
        yaw=_yaw(trials, cfg),
        servo_xy=servo_xy,
        servo_yaw=_servo_fit(trials, "yaw", cfg),
        sideways_model_zero_latency=_sideways_model(trials, cfg, servo_xy, 0.0),
        sideways_model_fitted_latency=_sideways_model(trials, cfg, servo_xy, servo_xy.latency_s),
        sideways_pushes=_pushes(trials, cfg),
        grip=_grip_offset(trials, cfg),
        vibration=_motion_vibration(trials),
        settings=_plain({k: v for k, v in dataclasses.asdict(cfg).items()}),
    )


# ----------------------------------------------------------------------------- simulation check


@dataclass(frozen=True)
class SimCheck:
    """The same estimators applied to short simulations of the identified robot."""

    sim_overrides: dict
    rest: RestNoise
    sideways: BinnedRelation
    yaw: BinnedRelation
    servo_xy: LagFit  # fitted on the sideways trial
    servo_yaw: LagFit  # fitted on the rotation trial
    rest_moving_share: float  # share of an admitting unheld robot's ticks where it crept (faster than "still")
    sideways_trial_s: float
    rotation_trial_s: float
    # The real log's forces driving the simulated robot (no person, no board forces): the robot's
    # own force–velocity relation under the real excitation, on the real log's ticks and gaps.
    replay_sideways: BinnedRelation
    replay_servo_xy: LagFit
    replay_servo_yaw: LagFit
    # The same replay with the identified x/y dead time added to the simulated servo.
    replay_dead_time_s: float
    replay_dead_time_sideways: BinnedRelation
    sideways_pushes: Pushes  # of the simulated person's sideways trial
    grip: GripOffset  # of a simulated impedance trial

    def to_dict(self) -> dict:
        return _plain(dataclasses.asdict(self))


SIM_DATASET = {"max_gap_ms": 200, "calibration": {"offsets": {"fx": -3.6, "fy": 3.0, "fz": -14.5},
                                                  "ty_correction": "running2hmms", "joint7_name": "J7"}}


def sim_config_for(ident: RobotIdentification, base=None):
    """``base`` (default SimConfig()) with the identified servo lags and sensor noise."""
    from pipeline.sim.config import SimConfig, sim_config_from_dict

    base = base or SimConfig()
    section = base.to_dict()
    for group, values in ident.sim_overrides().items():
        section[group] = {**section[group], **values}
    return sim_config_from_dict(section)


class _ReplaySensor:
    """Stands in for the sensor model: hands the controller a recorded wrench, one row per control step."""

    def __init__(self, rows: list[list[float]]):
        self._rows, self._next = rows, 0

    def read(self, sensordata, yaw: float, speed: float = 0.0) -> list[float]:
        row = self._rows[min(self._next, len(self._rows) - 1)]
        self._next += 1
        return row


def replay_forces(trials: list[_Trial], sim_cfg, scene=None) -> list[_Trial]:
    """Each trial's calibrated forces driving the simulated robot in impedance mode; its pose replaced.

    The forces are handed to the controller as the robot would have read them (the calibration
    offsets put back, each 25 Hz sample held for its control steps); nobody holds the board. The
    workspace is opened so that the log's wanderings are not clipped. Velocities are taken on the
    real trial's ticks with its gaps, so the estimators see the same ticks as for the real log.
    """
    from pipeline.sim.campaign import fixed_mode, run_loop
    from pipeline.sim.scene import build_scene

    wide = (-1e3, 1e3)
    sim_cfg = dataclasses.replace(sim_cfg, robot=dataclasses.replace(
        sim_cfg.robot, workspace_x=wide, workspace_y=wide, workspace_yaw=wide))
    scene = scene or build_scene(sim_cfg)
    r = sim_cfg.robot
    offsets = np.array([r.calibration_fx, r.calibration_fy, r.calibration_fz, 0.0, 0.0, 0.0])
    out = []
    for tr in trials:
        steps = max(1, int(round(_tick_s([tr]) * r.control_hz)))
        rows = np.repeat(tr.wrench - offsets, steps, axis=0).tolist()
        record = run_loop(sim_cfg, scene, (0.0, 0.0, 0.0), None, fixed_mode("impedance"), "impedance",
                          _ReplaySensor(rows), len(rows) / r.control_hz)
        pose = record.pose[::steps][: len(tr.t)]
        x, y, yaw = pose[:, 0], pose[:, 1], np.unwrap(pose[:, 2])
        v_long, v_lat, rate = _velocities(tr.t, x, y, yaw, tr.gap)
        out.append(dataclasses.replace(tr, yaw=yaw, v_long=v_long, v_lat=v_lat, yaw_rate=rate))
    return out


def simulate_check(ident: RobotIdentification, frames: pl.DataFrame, seed: int = 2016,
                   cfg: IdentifyConfig = IdentifyConfig(), sim_cfg=None,
                   sideways_speeds_m_s: tuple[float, ...] = (0.1, 0.15, 0.1, 0.15),
                   leave_out: LeaveOut | None = None) -> SimCheck:
    """Simulate the identified robot and estimate the same quantities as from the real log.

    - replay (``frames``: the real log the identification came from): its forces drive the simulated robot
      (:func:`replay_forces`); the force–velocity relation and the servo fits of the robot alone;

    - rest: no person, the robot holding its pose, one independent run per real still stretch
      (same durations), sensor model with the identified noise; every tick counts; and the share of
      ticks an admitting robot (impedance mode) creeps with the same sensor;
    - sideways: a translation-mode trial, the person translating sideways at
      ``sideways_speeds_m_s`` (intended; one attempt each, alternating directions);
    - yaw: a rotation-mode trial at the protocol's self-selected rotation speed;
    - grip offset: an impedance-mode trial of the simulated person.
    ``sim_cfg``: the SimConfig to run (default: :func:`sim_config_for` ``ident``); ``leave_out``: the
    ticks the identification left out, left out of the replay too.
    """
    from pipeline.core.config import DatasetConfig
    from pipeline.io.ingest import resample
    from pipeline.sim.campaign import fixed_mode, held_rest, run_loop, simulate_trial, to_trial_data, trial_spec
    from pipeline.sim.person import seed_sequence
    from pipeline.sim.scene import build_scene
    from pipeline.sim.sensor import SensorModel

    sim_cfg = sim_cfg or sim_config_for(ident)
    dataset = DatasetConfig.from_dict("sim", SIM_DATASET)
    scene = build_scene(sim_cfg)
    dt = 1.0 / sim_cfg.robot.control_hz

    # The log's still stretches stood still although their Fx often passed the ±3 N dead zone
    # (nobody at the board: median 2.9 N, a tenth above 4.8 N): the robot was not admitting there.
    # So the sensor is compared at a held robot, one independent run per real still stretch (same
    # durations), every tick; an admitting robot with the same sensor creeps (the drift and the
    # calibration's residual against the dead zone): the share of its ticks that moved is reported.
    held_frames, admitting_frames = [], []
    for k, duration in enumerate(ident.rest.stretch_s):
        rng_held, rng_admitting = (np.random.default_rng(s) for s in seed_sequence(seed, f"identify:rest:{k}").spawn(2))
        held = held_rest(sim_cfg, scene, (0.0, 0.0, 0.0), SensorModel(sim_cfg.sensor, rng_held, dt), duration + 0.2)
        held_frames.append(resample(to_trial_data(held, {"dataset": "sim", "trial_id": f"rest_{k:02d}"}, sim_cfg), dataset))
        record = run_loop(sim_cfg, scene, (0.0, 0.0, 0.0), None, fixed_mode("impedance"), "impedance",
                          SensorModel(sim_cfg.sensor, rng_admitting, dt), duration + 0.2)
        trial = to_trial_data(record, {"dataset": "sim", "trial_id": f"rest_{k:02d}"}, sim_cfg)
        admitting_frames.append(resample(trial, dataset))
    rest = _rest_noise(_trials(pl.concat(held_frames, how="diagonal_relaxed"), cfg), cfg, still_only=False, fit=False)
    rest_trials = _trials(pl.concat(admitting_frames, how="diagonal_relaxed"), cfg)
    speed = np.concatenate([np.hypot(tr.v_long, tr.v_lat) for tr in rest_trials])
    rate = np.concatenate([np.abs(tr.yaw_rate) for tr in rest_trials])
    valid = np.isfinite(speed)
    moving_share = float(np.mean((speed[valid] >= cfg.still_speed_m_s) | (rate[valid] >= cfg.still_yaw_rate_rad_s)))

    def trial_frames(campaign: str, path: str, speeds: tuple[float, ...] | None):
        trial_id = f"{campaign}_00" if path == "rotation" else f"{campaign}_01"
        spec = trial_spec(campaign, trial_id, sim_cfg, seed)
        if speeds is not None:
            attempts = tuple(dataclasses.replace(spec.attempts[i % len(spec.attempts)], speed=float(v))
                             for i, v in enumerate(speeds))
            spec = dataclasses.replace(spec, attempts=attempts)
        trial = simulate_trial(spec, sim_cfg, seed, scene=scene)
        frames = resample(trial, dataset)
        return frames, float(frames["t_s"].max())

    sideways_frames, sideways_s = trial_frames("train_translation", "translation", sideways_speeds_m_s)
    rotation_frames, rotation_s = trial_frames("train_rotation", "rotation", None)
    sideways_trials, rotation_trials = _trials(sideways_frames, cfg), _trials(rotation_frames, cfg)
    impedance_frames, _ = trial_frames("train_impedance", "impedance", None)
    real_trials = _trials(frames, cfg, leave_out)
    replayed = replay_forces(real_trials, sim_cfg, scene)
    # the dead time is a controller setting (no new scene): the identified one, on x and y
    dead_time = ident.servo_xy.latency_s
    replayed_delayed = replayed
    if sim_cfg.servo.dead_time_s != dead_time:  # a simulator configured with it needs no second replay
        delayed_cfg = dataclasses.replace(sim_cfg, servo=dataclasses.replace(sim_cfg.servo, dead_time_s=dead_time))
        replayed_delayed = replay_forces(real_trials, delayed_cfg, scene)
    return SimCheck(ident.sim_overrides(), rest, _sideways(sideways_trials, cfg), _yaw(rotation_trials, cfg),
                    _servo_fit(sideways_trials, "xy", cfg), _servo_fit(rotation_trials, "yaw", cfg),
                    moving_share, sideways_s, rotation_s, _sideways(replayed, cfg),
                    _servo_fit(replayed, "xy", cfg), _servo_fit(replayed, "yaw", cfg),
                    dead_time, _sideways(replayed_delayed, cfg), _pushes(sideways_trials, cfg),
                    _grip_offset(_trials(impedance_frames, cfg), cfg))


# ----------------------------------------------------------------------------- table and run


TOLERANCE = 0.25


def _comparisons(ident: RobotIdentification, check: SimCheck | None) -> list[tuple[str, str, float | None, float | None]]:
    """(quantity, unit, real, simulated) in table order."""
    sim = check
    r = ident.settings["robot"]
    ref = f"{ident.sideways.reference_rate:g} m/s"
    delayed = f"with the identified {sim.replay_dead_time_s:g} s dead time" if sim else "with the identified dead time"
    rows = [
        (f"robot, the log's forces: |Fy| at {ref} sideways", "N", ident.sideways.at_reference,
         sim.replay_sideways.at_reference if sim else None),
        ("robot, the log's forces: |Fy| per sideways speed (slope)", "N·s/m", ident.sideways.slope,
         sim.replay_sideways.slope if sim else None),
        (f"robot {delayed}, the log's forces: |Fy| at {ref} sideways", "N", ident.sideways.at_reference,
         sim.replay_dead_time_sideways.at_reference if sim else None),
        (f"robot {delayed}, the log's forces: |Fy| per sideways speed (slope)", "N·s/m", ident.sideways.slope,
         sim.replay_dead_time_sideways.slope if sim else None),
        ("robot, the log's forces: x/y speed per force beyond dead zone (fit: fraction/b)", "m/(N·s)",
         ident.servo_xy.fraction / r["b_y"], sim.replay_servo_xy.fraction / r["b_y"] if sim else None),
        ("robot, the log's forces: yaw rate per Tz (fit: fraction/c)", "rad/(N·m·s)", ident.servo_yaw.fraction / r["c_z"],
         sim.replay_servo_yaw.fraction / r["c_z"] if sim else None),
        (f"simulated person: |Fy| at {ref} sideways", "N", ident.sideways.at_reference,
         sim.sideways.at_reference if sim else None),
        ("simulated person: |Fy| per sideways speed (slope)", "N·s/m", ident.sideways.slope,
         sim.sideways.slope if sim else None),
    ]
    for i, axis in ((0, "Fx"), (1, "Fy"), (5, "Tz")):
        unit = "N" if axis.startswith("F") else "N·m"
        rows.append((f"rest sd {axis}", unit, ident.rest.total_sd[i], sim.rest.total_sd[i] if sim else None))
    for i, axis in ((0, "Fx"), (4, "Ty"), (5, "Tz")):
        unit = "N" if axis.startswith("F") else "N·m"
        rows.append((f"rest tick-to-tick change sd {axis}", unit, ident.rest.step_sd[i],
                     sim.rest.step_sd[i] if sim else None))
    for i, axis in ((0, "Fx"), (4, "Ty"), (5, "Tz")):
        rows.append((f"rest lag-1 autocorrelation {axis} (25 Hz)", "", ident.rest.lag1[i], sim.rest.lag1[i] if sim else None))
    rows.append(("grip offset below the sensor (Tx on Fy)", "m", ident.grip.from_tx_m, sim.grip.from_tx_m if sim else None))
    rows.append(("grip offset below the sensor (−Ty on Fx)", "m", ident.grip.from_ty_m, sim.grip.from_ty_m if sim else None))
    return rows


def carried_share(held_fz_n: float, unheld_fz_n: float, mass_kg: float) -> float:
    """Share of the board's weight the hand carried at rest: the still Fz with the hand on the board
    against let go, over the board's weight (NaN when either was not seen)."""
    return abs(unheld_fz_n - held_fz_n) / (mass_kg * GRAVITY)


def _weight_note(rest: RestNoise) -> str:
    """The share of the board's weight the hand carried at rest (the person model's weight_share)."""
    from pipeline.sim.config import BoardConfig, PersonConfig

    if not (math.isfinite(rest.held_fz_n) and math.isfinite(rest.unheld_fz_n)):
        return "Hand's share of the board's weight: not identifiable (no still stretch with and without the hand)."
    mass = BoardConfig().mass_kg
    share = carried_share(rest.held_fz_n, rest.unheld_fz_n, mass)
    low, high = PersonConfig().weight_share
    return (f"Hand's share of the board's weight at rest: median still Fz {rest.held_fz_n:.2f} N with the hand on the "
            f"board, {rest.unheld_fz_n:.2f} N let go, so the hand carried {share * mass * GRAVITY:.2f} N of "
            f"{mass * GRAVITY:.2f} N ({share:.2f}); the person model draws weight_share from {low:g}-{high:g}.")


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _pushes_note(real: Pushes, simulated: Pushes | None, settings: dict) -> str:
    def describe(p: Pushes) -> str:
        if not p.n:
            return "none"
        return (f"{p.n}, median {_fmt(p.median_duration_s)} s long, peak {_fmt(p.median_peak_speed_m_s)} m/s "
                f"and {_fmt(p.median_peak_force_n)} N")
    text = (f"Sideways pushes (|v_y| >= {settings['fit_min_speed_m_s']:g} m/s for >= {settings['min_push_s']:g} s): "
            f"real log {describe(real)}")
    if simulated is not None:
        text += f"; simulated person {describe(simulated)}"
    return text + "."


def _noise_note(rest: RestNoise) -> str:
    m = rest.model
    if m is None:
        return "Rest noise model: not fitted."
    parts = ", ".join(f"{a} {w:.3g}/{s:.3g}/{t:.2g} s/{d:.3g}" for a, w, s, t, d in
                      zip(AXES, m.white_sd, m.smooth_sd, m.smooth_tau_s, m.drift_sd))
    return (f"Rest noise model fitted to the still stretches (white sd / smooth sd / smooth τ / drift sd, drift τ "
            f"{m.drift_tau_s:g} s; Fz proposed from the unheld stretches): {parts}. Tick-to-tick change and lag-1 "
            "autocorrelation within still stretches (each stretch's mean removed).")


def comparison_table(ident: RobotIdentification, check: SimCheck | None, log_sha256: str, left_out: dict | None = None):
    """Real vs simulated force–velocity relations and rest noise, with a "within 25 %" column; ``left_out``:
    :func:`left_out_summary` (a note says what was left out)."""
    from pipeline.core.tables import Table

    rows = []
    for name, unit, real, simulated in _comparisons(ident, check):
        if real is None or simulated is None or not real:
            diff, ok = "n/a", "n/a"
        else:
            rel = (simulated - real) / abs(real)
            diff, ok = f"{100 * rel:+.0f} %", ("pass" if abs(rel) <= TOLERANCE else "fail")
        rows.append((name, unit, _fmt(real), _fmt(simulated), diff, ok))
    xy, yaw = ident.servo_xy, ident.servo_yaw
    notes = (
        f"Real: kuka2016 DataRecord log (sha256 {log_sha256[:16]}…); simulated: pipeline.sim as configured "
        "(the workflow's sim: section; its defaults are these identified values, except the yaw lag and the x/y dead time, see pipeline/sim/config.py).",
        _left_out_note(left_out),
        "\"robot, the log's forces\": the log's calibrated forces drive the simulated controller and servo "
        "(impedance mode, nobody at the board), estimated on the log's own ticks; the robot alone. "
        "\"robot with the identified dead time\": the same with the fitted latency added on x and y, which the "
        "simulator leaves out by default (it makes the simulated person's hand and the robot limit-cycle; "
        "see ServoConfig in pipeline/sim/config.py). "
        "\"simulated person\": a translation-mode trial of the simulated person (intended 0.10 and 0.15 m/s); "
        "robot and person together, so the person model's way of pushing enters.",
        f"Identified servo lag x/y {xy.lag_s:.3f} s (fraction {xy.fraction:.4f}, R² {xy.r2:.2f}, latency {xy.latency_s:.2f} s); "
        f"yaw {yaw.lag_s:.3f} s (fraction {yaw.fraction:.4f}, R² {yaw.r2:.2f}, latency {yaw.latency_s:.2f} s).",
        "Medians of |effort| per bin of |rate|, line through the bins weighted by tick counts; rest sd over still "
        f"stretches (>= {ident.settings['still_min_s']:g} s below {ident.settings['still_speed_m_s']:g} m/s); "
        "simulated rest: no person, the robot holding its pose, every tick (the log's still stretches stood although "
        "their Fx often passed the ±3 N dead zone)"
        + (f"; an admitting robot with the same sensor crept on {check.rest_moving_share:.0%} of its ticks." if check else "."),
        _pushes_note(ident.sideways_pushes, check.sideways_pushes if check else None, ident.settings),
        _noise_note(ident.rest),
        f"Grip offset: robust slope of Tx on Fy (|Fy| >= {ident.settings['offset_min_abs_force_n']:g} N, R² "
        f"{ident.grip.r2_tx:.2f}) and minus that of Ty on Fx (R² {ident.grip.r2_ty:.2f}; Ty also carries the hand's "
        "lift); simulated: an impedance-mode trial of the simulated person.",
        _weight_note(ident.rest),
        f"Diagnostic: the real forces through the fitted command structure give |Fy| at "
        f"{ident.sideways.reference_rate:g} m/s = {_fmt(ident.sideways_model_zero_latency.at_reference)} N without "
        f"latency and {_fmt(ident.sideways_model_fitted_latency.at_reference)} N with the fitted "
        f"{xy.latency_s:.2f} s.",
    )
    return Table(None, "robot_identification", "Robot identification: real log vs simulation",
                 ("quantity", "unit", "real", "simulated", "difference", "within 25 %"), tuple(rows), notes,
                 align="llrrrc")


def left_out_summary(frames: pl.DataFrame, found: WindowsInLog, cfg: IdentifyConfig = IdentifyConfig()) -> dict:
    """What the identification left out of ``frames``: the ticks of the test split's windows found in the log
    (:func:`windows_in_log`), how many of them the flange moved on, and into how many pieces the log was cut."""
    leave_out = found.ticks("test")
    kept = _trials(frames, cfg, leave_out)
    moving = left_moving = 0
    for tr in _trials(frames, cfg):
        fast = np.hypot(tr.v_long, tr.v_lat) >= cfg.fit_min_speed_m_s  # NaN → False
        moving += int(fast.sum())
        ticks = leave_out.get(tr.trial_id)
        if ticks is not None:
            left_moving += int(fast[np.isin(np.arange(len(tr.t)), ticks)].sum())
    return {
        "rule": "every tick of the log that carries a window of the real test split is left out of every estimator; "
                "the log is cut there, and each piece after a cut starts as after a gap",
        "sequences": found.sequences, "tolerance": found.tolerance, "min_observations": found.min_observations,
        "windows_searched": found.n_windows,
        "windows_found": {split: found.count(split) for split in sorted(found.n_windows)},
        "ticks": int(frames.height),
        "ticks_left_out": int(sum(len(t) for t in leave_out.values())),
        "moving_ticks": moving, "moving_ticks_left_out": left_moving,
        "pieces": len(kept),
        "windows": [dataclasses.asdict(w) for w in found.found],
    }


def _left_out_note(left_out: dict | None) -> str:
    if left_out is None:
        return "Every tick of the log is used (no labelled windows were given to leave out)."
    found = left_out["windows_found"]
    return (f"Left out: the {left_out['ticks_left_out']} ticks of the log ({left_out['moving_ticks_left_out']} of the "
            f"{left_out['moving_ticks']} where the flange moves faster than 3 cm/s) that carry the "
            f"{found.get('test', 0)} windows of the real test split found in it ({found.get('train', 0)} of the "
            f"train split's windows were found too, and kept); the log is cut there into {left_out['pieces']} pieces, "
            "each starting as after a gap.")


def run(frames_path: str | Path, out_json: str | Path, table_stem: str | Path | None, sim_check: bool = True,
        seed: int = 2016, cfg: IdentifyConfig = IdentifyConfig(), sim_cfg=None,
        real_sequences: str | Path | None = None) -> dict:
    """Identify from ``frames_path``; write ``out_json`` and (if ``table_stem``) the comparison table.

    The JSON carries the identified values, the proposed ``sim:`` overrides, the source hashes
    (the frames' ``sources`` metadata, and the original log's sha256 where the frames carry it)
    and, with ``sim_check``, the simulated values and the comparison. ``sim_cfg``: the simulator
    to compare (the workflow's ``sim:`` config); default: the identified values put into SimConfig().
    ``real_sequences``: labelled windows (``sequences.parquet``) that may have been cut from this log;
    the ticks of its test split's windows are left out of everything (:func:`windows_in_log`), and
    ``left_out`` in the JSON says how many.
    """
    from pipeline.core.fileio import read_parquet
    from pipeline.core.atomic import write_bytes_atomic
    from pipeline.io.sequences import read_sequences
    from pipeline.core.tables import write_table

    frames, metadata = read_parquet(frames_path, REQUIRED_COLUMNS)
    try:
        sources = json.loads(metadata.get("sources", "{}"))
    except json.JSONDecodeError:
        raise TrialFormatError(frames_path, "metadata sources", "expected JSON of {file: sha256}") from None
    if not sources:
        raise TrialFormatError(frames_path, "metadata sources", "expected the sha256 of the source log, got none")
    log_sha256 = None
    if "meta_source_sha256" in frames.columns:
        values = frames["meta_source_sha256"].unique().to_list()
        log_sha256 = values[0] if len(values) == 1 else None
    left_out = leave_out = None
    if real_sequences is not None:
        found = windows_in_log(frames, read_sequences(real_sequences))
        leave_out = found.ticks("test")
        left_out = left_out_summary(frames, found, cfg)
        log.info("%s: %d test-split windows found in the log, %d ticks left out", real_sequences,
                 found.count("test"), left_out["ticks_left_out"])
    ident = identify(frames, cfg, leave_out)
    check = simulate_check(ident, frames, seed, cfg, sim_cfg, leave_out=leave_out) if sim_check else None
    hash_for_table = log_sha256 or next(iter(sources.values()))
    comparison = [
        {"quantity": name, "unit": unit, "real": real, "simulated": simulated,
         "within_25_percent": (None if real is None or simulated is None or not real
                               else abs(simulated - real) <= TOLERANCE * abs(real))}
        for name, unit, real, simulated in _comparisons(ident, check)]
    document = _plain({
        "what": "robot identification from a real log",
        "frames": Path(frames_path).name,
        "dataset": metadata.get("dataset"),
        "frame": metadata.get("frame"),
        "sources": sources,
        "log_sha256": log_sha256,
        "left_out": left_out,
        "identification": ident.to_dict(),
        "proposed_sim_config": ident.sim_overrides(),
        "sim_check": check.to_dict() if check else None,
        "comparison": comparison,
    })
    text = json.dumps(document, indent=2, sort_keys=True, ensure_ascii=False) + "\n"
    if table_stem is not None:
        write_table(comparison_table(ident, check, hash_for_table, left_out), table_stem)
    write_bytes_atomic(Path(out_json), text.encode("utf-8"))
    return document
