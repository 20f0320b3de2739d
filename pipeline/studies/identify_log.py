"""The real log as the identification reads it: per-trial arrays, and the labelled windows cut from it.

The frames contract (``frames.parquet``, 25 Hz, calibrated wrench in the flange frame, flange pose in the
base frame) becomes one :class:`_Trial` per trial: velocities by central differences, held samples and
gaps (a logger that missed cycles), the settle time after a gap. 60 of the 120 translation windows of the kuka2016
training data were cut from this log (DataRecord.txt; none of the rotation ones): :func:`windows_in_log`
finds them tick by tick, and the ticks of the real test split's windows are left out of every estimator
(:func:`_trials` cuts the log there; :func:`left_out_summary` says how much), so that no value the
simulator takes from the log was measured on the test split.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import polars as pl
from scipy.ndimage import binary_dilation

from pipeline.core.config import AXES
from pipeline.core.errors import TrialFormatError
from pipeline.studies.identify_results import IdentifyConfig, _plain
from pipeline.core.catalog import TICK_S

if TYPE_CHECKING:
    from pipeline.io.sequences import SequenceSet

REQUIRED_COLUMNS = ("trial_id", "tick", "t_s", *AXES, "x", "y", "yaw")
PREDICTION_PREFIX = "predicted_"
MODE_CODES = {"rotation": "rotation", "translation": "translation", "impedance": "impedance"}
# Ticks to leave out of every estimator, by the frames' trial id (see windows_in_log)
LeaveOut = Mapping[str, np.ndarray]
# A window's observation is found at a tick when every feature agrees to this much: the Jahmm files print
# six decimals (rounding ≤ 5e-7); on the kuka2016 log every tolerance from 5e-7 to 1e-3 finds the same windows
WINDOW_TOLERANCE = 1e-5
# ... and the window is found when more than half of its observations are (the 25 Hz as-of resampling drops
# a log row when two fall within one tick: up to 9 of 25 on the kuka2016 log)
WINDOW_MIN_SHARE = 0.5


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
            out.append(_trial(part[int(a) : int(b)], f"{trial_id}#{j + 1}", cfg, prediction_columns, after_cut=a > 0))
    return out


def _trial(part: pl.DataFrame, trial_id: str, cfg: IdentifyConfig, prediction_columns: list[str], after_cut: bool = False) -> _Trial:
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
            gap[max(a - 1, 0) : min(b + 1, n)] = True  # the last fresh sample was held too
    # ticks since the last gap tick (large before the first gap; a cut is a gap just before the segment)
    last_gap = np.where(gap, np.arange(n), -1 if after_cut else -(10**9))
    last_gap = np.maximum.accumulate(last_gap)
    tick_s = float(np.median(np.diff(t))) if n > 1 else TICK_S
    settled = (np.arange(n) - last_gap) * tick_s >= cfg.settle_after_gap_s
    v_long, v_lat, rate = _velocities(t, x, y, yaw, gap)
    predictions = {c[len(PREDICTION_PREFIX) :]: part[c].cast(pl.String).to_numpy() for c in prediction_columns}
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
    steps = np.concatenate([np.diff(tr.t) for tr in trials if len(tr.t) > 1] or [np.array([TICK_S])])
    return float(np.median(steps))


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


def windows_in_log(
    frames: pl.DataFrame, sequences: SequenceSet, tolerance: float = WINDOW_TOLERANCE, min_share: float = WINDOW_MIN_SHARE
) -> WindowsInLog:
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
        raise TrialFormatError(sequences.source, "metadata.features", f"expected features the frames have ({list(AXES)}), got {missing}")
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
        found.append(
            WindowInLog(
                str(meta["trial_id"][i]),
                str(meta["intent"][i]),
                str(meta["split"][i]),
                str(trial_ids[rows[0]]),
                int(ticks[min(rows)]),
                int(ticks[max(rows)]),
                len({k for k, _ in kept}),
            )
        )
    n_windows = {split: int(n) for split, n in sorted(meta.group_by("split").len().iter_rows())}
    return WindowsInLog(Path(sequences.source).name, tolerance, need, n_windows, tuple(found))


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
        "sequences": found.sequences,
        "tolerance": found.tolerance,
        "min_observations": found.min_observations,
        "windows_searched": found.n_windows,
        "windows_found": {split: found.count(split) for split in sorted(found.n_windows)},
        "ticks": int(frames.height),
        "ticks_left_out": int(sum(len(t) for t in leave_out.values())),
        "moving_ticks": moving,
        "moving_ticks_left_out": left_moving,
        "pieces": len(kept),
        "windows": [dataclasses.asdict(w) for w in found.found],
    }
