"""The estimators of the robot identification, each on the per-trial arrays of a log (or a simulation).

The 2016 program set, every 10 ms, a SmartServo destination relative to the MEASURED pose,
displaced by the admittance velocity × dt (Table 2 law, eqs. 17–19, dead zone ±3 N on Fx, Fy);
the servo executed each step only partly. With the servo as a first-order lag ``lag`` the
realised part of each step is the fraction ``1 − exp(−dt/lag)``, so in the flange frame

    realised velocity(t) ≈ fraction · admittance velocity(t − latency)

where the admittance velocity is what the program computed from the calibrated forces it
measured. Estimated from frames (``frames.parquet``, 25 Hz, flange frame z up):

- (a) the rest noise: sd of the calibrated wrench over still stretches (flange speed below a
  threshold for ≥ 1 s), split into a fast part (sd within 1-s windows) and a slow part (sd of
  the 1-s means, less the fast part's share); its tick-to-tick change and lag-1
  autocorrelation; and the sensor's noise model (white + smooth + drift per axis) fitted to the
  stretches' autocovariance, tick-to-tick change and window means (:class:`NoiseFit`);
- the grip's mounting offset: how far below the sensor's origin the board's axis lies, from the
  torque a force makes about the sensor (:class:`GripOffset`);
- (b) the force–velocity relation: median |Fy| per bin of sideways flange speed, and median |Tz|
  per bin of yaw rate, each with a weighted straight line through the bins;
- (c) the servo fraction (hence the lag) for x/y and for yaw: least squares of the measured
  flange-frame velocity on the admittance velocity recomputed from the measured forces, over
  the log's moving, gap-free stretches, with the latency picked from a small grid;
- the motion vibration: the wrench estimate's roughness while the flange moves (:class:`MotionVibration`).

Signs: the fit finds the sign relating each force axis to its velocity (+1 when the frames
follow the contract's passive convention) and works with magnitudes elsewhere, so it does not
depend on how a recording's flange frame was turned into the contract's.

Each estimator comes twice: a public one on frames (``rest_noise``, ``servo_fit``, …) and a private one
on the trials (``_rest_noise``, ``_servo_fit``, …) that :func:`pipeline.studies.identify.identify` and
the re-simulation (:mod:`pipeline.studies.identify_resim`) call on trials they already hold.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import polars as pl
from scipy.optimize import least_squares, minimize_scalar, nnls
from scipy.signal import lfilter

from pipeline.core.config import AXES
from pipeline.studies.identify_log import PREDICTION_PREFIX, LeaveOut, _check_frames, _dilate, _runs, _tick_s, _Trial, _trials
from pipeline.studies.identify_results import (
    BinnedRelation,
    GripOffset,
    IdentifyConfig,
    LagFit,
    MotionVibration,
    NoiseFit,
    Pushes,
    RestNoise,
)

log = logging.getLogger(__name__)


# ----------------------------------------------------------------------------- (a) rest noise


def rest_noise(
    frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(), still_only: bool = True, leave_out: LeaveOut | None = None
) -> RestNoise:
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
                chunk = values[w0 : w0 + window]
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
            unheld_model = _fit_noise(_Moments(unheld_stretches, cfg.noise_lags, window), tick_s, cfg, drift_taus_s=(model.drift_tau_s,))
    held_fz = float(np.median(np.concatenate(fz_parts[False]))) if fz_parts[False] else math.nan
    unheld_fz = float(np.median(np.concatenate(fz_parts[True]))) if fz_parts[True] else math.nan
    unheld_median = tuple(float(v) for v in np.median(np.vstack(unheld_samples), axis=0)) if unheld_samples else ()
    return RestNoise(
        n_ticks=len(pooled),
        n_stretches=len(samples),
        n_windows=len(windows),
        stretch_s=tuple(round(s, 3) for s in stretch_s),
        total_sd=tuple(float(v) for v in pooled.std(axis=0, ddof=1)),
        fast_sd=fast,
        slow_sd=slow,
        unheld_n_ticks=unheld_n,
        unheld_fast_sd=unheld_fast,
        unheld_slow_sd=unheld_slow,
        step_sd=tuple(math.sqrt(m[1]) for m in measured),
        lag1=tuple(float(m[0][1] / m[0][0]) for m in measured),
        model=model,
        unheld_model=unheld_model,
        held_fz_n=held_fz,
        unheld_fz_n=unheld_fz,
        unheld_median=unheld_median,
    )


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


def _fit_noise(moments: _Moments, tick_s: float, cfg: IdentifyConfig, drift_taus_s: tuple[float, ...] | None = None) -> NoiseFit:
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
            log_tau = float(minimize_scalar(lambda g: solve(axis, g, drift)[1], bounds=bounds, method="bounded", options={"xatol": 1e-3}).x)
        variances, residual = solve(axis, log_tau, drift)
        return log_tau, variances, residual

    fitted_axes = [i for i in range(len(AXES)) if AXES[i] != "fz"] if len(drift_taus_s) > 1 else range(len(AXES))
    by_tau = {tau: sum(best(i, drifts[tau], False)[2] ** 2 for i in fitted_axes) for tau in drift_taus_s}
    drift_tau = min(by_tau, key=by_tau.get)
    fits = [best(i, drifts[drift_tau], True) for i in range(len(AXES))]
    sd = np.sqrt(np.array([f[1] for f in fits]))
    return NoiseFit(
        lags=moments.lags,
        drift_tau_s=float(drift_tau),
        white_sd=tuple(float(v) for v in sd[:, 0]),
        smooth_sd=tuple(float(v) for v in sd[:, 1]),
        smooth_tau_s=tuple(math.exp(f[0]) for f in fits),
        drift_sd=tuple(float(v) for v in sd[:, 2]),
        relative_residual=tuple(float(f[2]) for f in fits),
        residual_by_drift_tau={f"{tau:g}": math.sqrt(v) for tau, v in by_tau.items()},
    )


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


def grip_offset(frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(), leave_out: LeaveOut | None = None) -> GripOffset:
    """The grip's mounting offset below the sensor (see :class:`GripOffset`)."""
    _check_frames(frames)
    return _grip_offset(_trials(frames, cfg, leave_out), cfg)


def _grip_offset(trials: list[_Trial], cfg: IdentifyConfig) -> GripOffset:
    wrench = np.vstack([tr.wrench[tr.fresh & ~tr.gap] for tr in trials])
    fx, fy, tx, ty = wrench[:, 0], wrench[:, 1], wrench[:, 3], wrench[:, 4]
    side, along = np.abs(fy) >= cfg.offset_min_abs_force_n, np.abs(fx) >= cfg.offset_min_abs_force_n
    if side.sum() < 10 or along.sum() < 10:
        raise ValueError(
            f"frames have too few ticks with |Fx| or |Fy| >= {cfg.offset_min_abs_force_n} N "
            f"for the grip offset (got {int(along.sum())}, {int(side.sum())}; expected >= 10)"
        )
    slope_tx, r2_tx = _robust_line(fy[side], tx[side])
    slope_ty, r2_ty = _robust_line(fx[along], ty[along])
    return GripOffset(int(side.sum()), int(along.sum()), slope_tx, -slope_ty, r2_tx, r2_ty, slope_tx)


# ----------------------------------------------------------------------------- (b) force–velocity


def sideways_relation(frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(), leave_out: LeaveOut | None = None) -> BinnedRelation:
    """|Fy| (N) against sideways flange speed (m/s) over sideways translation stretches."""
    _check_frames(frames)
    return _sideways(_trials(frames, cfg, leave_out), cfg)


def yaw_relation(frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(), leave_out: LeaveOut | None = None) -> BinnedRelation:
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
    return _binned(
        np.concatenate(rates), np.concatenate(efforts), cfg.speed_bins_m_s, cfg.reference_speed_m_s, "m/s", "N", cfg.min_bin_ticks
    )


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
        vx = (
            _shift(_model_velocity(admittance_velocity(tr.wrench[:, 0], r.m_x, r.b_x, r.dead_zone_n, steps, control_dt), steps), lag_ticks)
            * fit.fraction
        )
        vy = (
            _shift(_model_velocity(admittance_velocity(tr.wrench[:, 1], r.m_y, r.b_y, r.dead_zone_n, steps, control_dt), steps), lag_ticks)
            * fit.fraction
        )
        lat = np.abs(vy)
        ok = np.isfinite(lat) & np.isfinite(tr.v_lat) & tr.settled & (np.abs(vx) <= cfg.sideways_max_long_ratio * lat)
        rates.append(lat[ok])
        efforts.append(np.abs(tr.wrench[ok, 1]))
    return _binned(
        np.concatenate(rates), np.concatenate(efforts), cfg.speed_bins_m_s, cfg.reference_speed_m_s, "m/s", "N", cfg.min_bin_ticks
    )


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
    return _binned(
        np.concatenate(rates), np.concatenate(efforts), cfg.rate_bins_rad_s, cfg.reference_rate_rad_s, "rad/s", "N·m", cfg.min_bin_ticks
    )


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
    return BinnedRelation(
        rate_unit,
        effort_unit,
        tuple(float(e) for e in edges),
        tuple(counts),
        tuple(medians),
        int(sum(counts)),
        intercept,
        slope,
        float(reference),
        at_ref,
    )


# ----------------------------------------------------------------------------- (c) servo lag


def admittance_velocity(
    force: np.ndarray, mass: float, damping: float, dead_zone: float, steps_per_tick: int, control_dt: float
) -> np.ndarray:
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


def servo_fit(frames: pl.DataFrame, kind: str, cfg: IdentifyConfig = IdentifyConfig(), leave_out: LeaveOut | None = None) -> LagFit:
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
        axes=axes,
        n_ticks=int(n * len(axes)),
        fraction=fraction,
        lag_s=_lag(fraction, control_dt),
        latency_s=float(cfg.latencies_s[best]),
        signs=signs,
        r2=r2,
        residual_sd=sd,
        fraction_zero_latency=fits[zero][0],
        lag_zero_latency_s=_lag(fits[zero][0], control_dt),
        r2_zero_latency=fits[zero][1],
        r2_by_latency=tuple(f[1] for f in fits),
        mode_hypotheses=hypotheses,
    )


def motion_vibration(
    frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(), leave_out: LeaveOut | None = None
) -> MotionVibration | None:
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
        n_ticks=int(len(r)),
        n_moving_ticks=int(m.sum()),
        still_sd=tuple(float(x) for x in np.sqrt(still_var)),
        moving_sd=tuple(float(x) for x in r[m].std(axis=0)),
        speed_scale_m_s=v0,
        excess=tuple(float(x) for x in np.maximum(coef[1], 0.0)),
        yaw_scales_rad_s=yaw_scales,
        yaw_excess=tuple(yaw_excess),
        from_fx=tuple(float(x) for x in from_fx),
        from_fy=tuple(float(x) for x in from_fy),
        xy_corr=float(np.corrcoef(r[m, 0], r[m, 1])[0, 1]),
    )
