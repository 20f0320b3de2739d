"""Ingest: MCAP trials → ``frames.parquet``, one row per 40 ms tick (DESIGN.md stage 3).

Resampling is causal: each tick takes the latest sample at or before it (a backward as-of
join), as the online recognizer would have seen it; nothing is interpolated from the future.
The grid runs from the first to the last wrench sample of each trial, both ends inclusive.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.core.config import AXES, FRAME_SIGNS, FRAME_YAW, Calibration, DatasetConfig
from pipeline.core.errors import TrialFormatError
from pipeline.core.fileio import sha256_file, write_parquet
from pipeline.io.mcap_trial import read_trial
from pipeline.io.recorded import annotated_intents, check_known_trials, default_metadata, read_annotations, read_trial_table, trial_id_of
from pipeline.core.trial import INTENTS, METADATA_KEYS, MODES, PREDICTIONS, LabelSeries, TrialData, metadata_problem

log = logging.getLogger(__name__)

UNKNOWN = "unknown"
UNIT_QUATERNION_TOLERANCE = 0.01  # |norm - 1| of a pose's orientation; float32 rounding is ~1e-7
MAX_JOINT_RAD = 2 * np.pi  # the calibration joint is revolute: an angle beyond ±2π is damage
MODE_DTYPE = pl.Enum(list(MODES) + [UNKNOWN])
INTENT_DTYPE = pl.Enum(list(INTENTS) + [UNKNOWN])

UNITS = {
    "t_s": "s",
    "fx": "N",
    "fy": "N",
    "fz": "N",
    "tx": "N·m",
    "ty": "N·m",
    "tz": "N·m",
    "x": "m",
    "y": "m",
    "yaw": "rad",
}
# Metadata keys that become frame columns; the rest of the record is kept as meta_<key>.
_METADATA_COLUMNS = tuple(k for k in METADATA_KEYS if k not in ("trial_id", "config_hash", "software_version"))


def calibrate(wrench: np.ndarray, calibration: Calibration, joint7: np.ndarray | None = None) -> np.ndarray:
    """Calibrated wrench, shape (n, 6) [fx fy fz tx ty tz], from the raw one (kuka2016 README).

    ``joint7`` (rad, shape (n,)) is needed by the 2016 programs' Ty corrections.
    """
    out = wrench + np.array([calibration.offsets[a] for a in AXES])
    if calibration.ty_correction == "none":
        return out
    if joint7 is None:
        raise ValueError(f"Ty correction {calibration.ty_correction!r} needs joint {calibration.joint7_name}")
    j7 = joint7
    ty = out[:, 4]
    if calibration.ty_correction == "running2hmms":
        ty = ty - np.where(j7 > 0, 0.8 * j7, 0.0)
        ty = ty - np.where((j7 > -1.3) & (j7 < 0), 0.3 * j7, 0.0)
        ty = ty + np.where(j7 < -1.3, 0.3 * j7 + 0.6, 0.0)
    else:  # running4hmms: first test differs, and adds to the second for -1.3 < J7 < 0
        ty = ty - np.where(j7 > -1.3, 0.8 * j7, 0.0)
        ty = ty - np.where((j7 > -1.3) & (j7 < 0), 0.3 * j7, 0.0)
        ty = ty + np.where(j7 < -1.3, 0.3 * j7 + 0.6, 0.0)
    out[:, 4] = ty
    return out


def _at(t_ns: np.ndarray, i: int) -> str:
    return f"message {i} (t={int(t_ns[i])} ns)"


def _predicted_topic(cfg: DatasetConfig, name: str) -> str:
    return cfg.topics["predicted"] + (f"/{name}" if name else "")


def _check_wrench(wrench, source: Path, topic: str, cfg: DatasetConfig, max_gap_ms: float | None = None) -> None:
    """Finite, within the dataset's plausibility limits, time increasing (and no gap beyond ``max_gap_ms``)."""
    t = wrench.t_ns
    values = np.hstack([wrench.force, wrench.torque])
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise TrialFormatError(
            source,
            f"{topic} {('force', 'torque')[col // 3]}.{'xyz'[col % 3]}",
            f"expected finite values, got {values[row, col]} at message {row} (t={t[row]} ns)",
        )
    for part, vectors, key, limit, unit in (
        ("force", wrench.force, "max_force_n", cfg.max_force_n, "N"),
        ("torque", wrench.torque, "max_torque_nm", cfg.max_torque_nm, "N·m"),
    ):
        with np.errstate(over="ignore"):
            length = np.hypot(np.hypot(vectors[:, 0], vectors[:, 1]), vectors[:, 2])
        if (length > limit).any():
            i = int(np.argmax(length > limit))
            parts = ", ".join(f"{a}={v:.6g}" for a, v in zip("xyz", vectors[i].tolist()))
            raise TrialFormatError(
                source, f"{topic} {part}", f"|{part[0].upper()}| = {length[i]:.6g} {unit} at {_at(t, i)} exceeds {key}={limit:g} ({parts})"
            )
    steps = np.diff(t)
    if (steps <= 0).any():
        i = int(np.argmax(steps <= 0))
        raise TrialFormatError(source, topic, f"time goes backwards at message {i + 1} ({t[i]} ns then {t[i + 1]} ns)")
    if max_gap_ms is not None and (steps > max_gap_ms * 1e6).any():
        i = int(np.argmax(steps > max_gap_ms * 1e6))
        raise TrialFormatError(source, topic, f"gap of {steps[i] / 1e6:.1f} ms after message {i} exceeds max_gap_ms={max_gap_ms:g}")


def _check_pose(pose, source: Path, where: str, cfg: DatasetConfig) -> None:
    """Time increasing, finite, within max_position_m, unit quaternions."""
    if (np.diff(pose.t_ns) <= 0).any():
        i = int(np.argmax(np.diff(pose.t_ns) <= 0)) + 1
        raise TrialFormatError(source, where, f"time goes backwards at message {i}")
    for part, array in (("position", pose.position), ("orientation", pose.orientation)):
        if not np.isfinite(array).all():
            i = int(np.argmax(~np.isfinite(array).all(axis=1)))
            raise TrialFormatError(source, f"{where} {part}", f"expected finite values, got {array[i].tolist()} at {_at(pose.t_ns, i)}")
    with np.errstate(over="ignore"):
        distance = np.hypot(np.hypot(pose.position[:, 0], pose.position[:, 1]), pose.position[:, 2])
    if (distance > cfg.max_position_m).any():
        i = int(np.argmax(distance > cfg.max_position_m))
        raise TrialFormatError(
            source,
            f"{where} position",
            f"|p| = {distance[i]:.6g} m at {_at(pose.t_ns, i)} exceeds max_position_m={cfg.max_position_m:g} ({pose.position[i].tolist()})",
        )
    norm = np.linalg.norm(pose.orientation, axis=1)
    if (np.abs(norm - 1) > UNIT_QUATERNION_TOLERANCE).any():
        i = int(np.argmax(np.abs(norm - 1) > UNIT_QUATERNION_TOLERANCE))
        raise TrialFormatError(
            source,
            f"{where} orientation",
            f"expected a unit quaternion, got norm {norm[i]:.6g} ({pose.orientation[i].tolist()}) at {_at(pose.t_ns, i)}",
        )


def check_trial(trial: TrialData, source: Path, cfg: DatasetConfig) -> None:
    """Refuse what the resampler must not see: metadata outside the contract, a non-finite or absurd
    wrench, time going backwards, long gaps, a pose that is not one, labels outside the contract."""
    problem = metadata_problem(trial.metadata)
    if problem is not None:
        raise TrialFormatError(source, f"metadata {problem[0]}", problem[1])
    topic = cfg.topics["wrench"]
    if len(trial.wrench.t_ns) < 1:
        raise TrialFormatError(source, topic, "expected at least one wrench message, got none")
    _check_wrench(trial.wrench, source, topic, cfg, max_gap_ms=cfg.max_gap_ms)
    if trial.pose is not None:
        _check_pose(trial.pose, source, cfg.topics["pose"], cfg)
    # what the Rerun recordings draw: the person's wrench at H and the board's pose (simulation)
    if trial.human_wrench is not None:
        _check_wrench(trial.human_wrench, source, cfg.topics["human_wrench"], cfg)
    if trial.object_pose is not None:
        _check_pose(trial.object_pose, source, cfg.topics["object_pose"], cfg)
    labels = [(cfg.topics["mode"], trial.mode, MODES), (cfg.topics["intent"], trial.intent, INTENTS)]
    labels += [(_predicted_topic(cfg, name), series, PREDICTIONS) for name, series in sorted(trial.predicted.items())]
    for where, series, allowed in labels:
        if series is None:
            continue
        if (np.diff(series.t_ns) < 0).any():
            i = int(np.argmax(np.diff(series.t_ns) < 0)) + 1
            raise TrialFormatError(source, where, f"time goes backwards at message {i}")
        wrong = [i for i, v in enumerate(series.values) if v not in allowed]
        if wrong:
            i = wrong[0]
            raise TrialFormatError(source, where, f"expected one of {list(allowed)}, got {series.values[i]!r} at {_at(series.t_ns, i)}")


def _joint7(trial: TrialData, source: Path, cfg: DatasetConfig) -> np.ndarray:
    """The calibration's joint at each wrench sample (latest joint state at or before it), checked."""
    topic, name = cfg.topics["joints"], cfg.calibration.joint7_name
    joints = trial.joints
    if joints is None or name not in joints.names:
        raise TrialFormatError(source, topic, f"calibration needs joint {name!r}, not recorded")
    if (np.diff(joints.t_ns) < 0).any():
        i = int(np.argmax(np.diff(joints.t_ns) < 0)) + 1
        raise TrialFormatError(source, topic, f"time goes backwards at message {i}")
    angle = joints.position[:, joints.names.index(name)]
    bad = ~(np.abs(angle) <= MAX_JOINT_RAD)  # NaN too
    if bad.any():
        i = int(np.argmax(bad))
        raise TrialFormatError(
            source, f"{topic} {name}", f"expected a finite joint angle within ±2π rad, got {float(angle[i])!r} at {_at(joints.t_ns, i)}"
        )
    # The program corrected each sample with the joint angle it read in the same cycle.
    joint7 = _asof(trial.wrench.t_ns, joints.t_ns, {"j7": angle})["j7"].to_numpy()
    if np.isnan(joint7).any():
        raise TrialFormatError(source, topic, "no joint state at or before the first wrench sample")
    return joint7


def _asof(grid_ns: np.ndarray, sample_ns: np.ndarray, columns: dict[str, object]) -> pl.DataFrame:
    """Backward as-of join of samples onto the tick grid (latest sample at or before each tick).

    ``grid_ns`` is ascending. Where the samples are in time order and one lies at or before the
    first tick, each tick's sample is found with ``np.searchsorted`` (the last of equal times, as
    polars' ``join_asof`` takes); otherwise polars' ``join_asof`` does it (nulls before the first
    sample; samples out of order refused by polars).
    """
    if len(sample_ns) and len(grid_ns) and sample_ns[0] <= grid_ns[0] and not (np.diff(sample_ns) < 0).any():
        at = np.searchsorted(sample_ns, grid_ns, side="right") - 1
        return pl.DataFrame(
            {name: values[at] if isinstance(values, np.ndarray) else pl.Series(name, values).gather(at) for name, values in columns.items()}
        )
    left = pl.DataFrame({"t_ns": grid_ns})
    right = pl.DataFrame({"t_ns": sample_ns, **columns})
    return left.join_asof(right, on="t_ns", strategy="backward").drop("t_ns")


def _labels(grid_ns: np.ndarray, series: LabelSeries | None, name: str, dtype) -> pl.Series:
    if series is None or len(series) == 0:
        return pl.Series(name, [UNKNOWN] * len(grid_ns), dtype=dtype)
    joined = _asof(grid_ns, series.t_ns, {name: list(series.values)})[name]
    return joined.fill_null(UNKNOWN).cast(dtype)


def resample(trial: TrialData, cfg: DatasetConfig, source: Path | str = "<memory>") -> pl.DataFrame:
    """One trial → frames on the 25 Hz grid (columns of the frames contract, DESIGN.md)."""
    source = Path(source)
    check_trial(trial, source, cfg)
    step = cfg.tick_ms * 1_000_000
    t0, t_end = int(trial.wrench.t_ns[0]), int(trial.wrench.t_ns[-1])
    grid = t0 + step * np.arange((t_end - t0) // step + 1, dtype=np.int64)

    raw = np.hstack([trial.wrench.force, trial.wrench.torque])
    joint7 = _joint7(trial, source, cfg) if cfg.calibration.ty_correction != "none" else None
    # Calibrate in the recording's own frame (as the robot program did), then turn into the contract's.
    wrench = calibrate(raw, cfg.calibration, joint7) * np.array([FRAME_SIGNS[cfg.frame][a] for a in AXES])
    frame = _asof(grid, trial.wrench.t_ns, {a: wrench[:, i] for i, a in enumerate(AXES)})
    # The contract's flange x may point the other way than the recording's (FRAME_YAW).
    yaw = np.angle(np.exp(1j * (trial.pose.yaw() + FRAME_YAW[cfg.frame])))
    pose = _asof(grid, trial.pose.t_ns, {"x": trial.pose.position[:, 0], "y": trial.pose.position[:, 1], "yaw": yaw})

    meta = trial.metadata
    trial_id = meta["trial_id"]  # required (check_trial)
    columns = [
        pl.Series("trial_id", [trial_id] * len(grid)),
        pl.Series("tick", np.arange(len(grid), dtype=np.int32)),
        pl.Series("t_s", (grid - t0) / 1e9),
    ]
    frame = (
        pl.DataFrame(columns)
        .hstack(frame)
        .hstack(pose)
        .with_columns(
            _labels(grid, trial.mode, "mode", MODE_DTYPE),
            _labels(grid, trial.intent, "intent", INTENT_DTYPE),
        )
    )
    for name, series in sorted(trial.predicted.items()):
        label = f"predicted_{name}" if name else "predicted"
        frame = frame.with_columns(_asof(grid, series.t_ns, {label: list(series.values)})[label])
    extras = {k: v for k, v in meta.items() if k not in METADATA_KEYS}
    frame = frame.with_columns(
        *[pl.lit(meta.get(k, ""), dtype=pl.String).alias(k) for k in _METADATA_COLUMNS],
        *[pl.lit(v, dtype=pl.String).alias(f"meta_{k}") for k, v in sorted(extras.items())],
    )
    return frame


def ingest(paths: Sequence[Path], cfg: DatasetConfig) -> pl.DataFrame:
    """Every trial of ``paths`` resampled and stacked (trials in the order given), with the dataset's
    trial table and annotations applied (:mod:`pipeline.io.recorded`)."""
    table = read_trial_table(cfg.trial_table) if cfg.trial_table else {}
    annotations = read_annotations(cfg.annotations) if cfg.annotations else {}
    frames, seen = [], {}
    for path in paths:
        default_id = trial_id_of(path)
        row = table.get(default_id)
        trial = read_trial(
            path,
            cfg.topics,
            required=("wrench", "pose"),
            default_metadata=default_metadata(cfg.trial_metadata, table, path),
            time_base=cfg.time_base,
            default_trial_id=default_id,
        )
        if row is not None and trial.metadata.get("metadata_from") != "config":
            raise TrialFormatError(
                cfg.trial_table,
                "trial",
                f"row {default_id!r} is for {path}, which has its own 'trial' Metadata record (the table is for files without one)",
            )
        frame = resample(trial, cfg, path)
        trial_id = frame["trial_id"][0]
        if trial_id in seen:
            # Two files of one trial would interleave their ticks in every later stage.
            raise TrialFormatError(path, "metadata trial_id", f"expected a unique trial id, {trial_id!r} is also in {seen[trial_id]}")
        seen[trial_id] = path
        if cfg.annotations:
            frame = _annotate(frame, annotations.get(trial_id, []), cfg.annotations, path)
        frames.append(frame)
    if not frames:
        raise TrialFormatError("ingest", "inputs", "expected at least one MCAP trial, got none")
    for csv_path, named in ((cfg.trial_table, table), (cfg.annotations, annotations)):
        if csv_path:
            check_known_trials(csv_path, named, list(seen))
    return pl.concat(frames, how="diagonal_relaxed")


def _annotate(frame: pl.DataFrame, intervals, csv_path: str, source: Path) -> pl.DataFrame:
    """The trial's intent from its annotation intervals (uncovered ticks keep the recorded intent)."""
    intents, covered = annotated_intents(frame["t_s"].to_numpy(), frame["intent"].cast(pl.String).to_list(), intervals)
    log.warning(
        "%s: %d of %d ticks labelled by %s (%d interval(s)); the others keep the recorded intent",
        source,
        covered,
        frame.height,
        csv_path,
        len(intervals),
    )
    return frame.with_columns(
        pl.Series("intent", intents, dtype=INTENT_DTYPE),
        pl.lit("annotations" if intervals else "recording", dtype=pl.String).alias("meta_intent_from"),
    )


def run(inputs: Sequence[str | Path], output: str | Path, cfg: DatasetConfig) -> pl.DataFrame:
    """Read MCAP trials, write ``frames.parquet`` with units, calibration and source hashes."""
    paths = [Path(p) for p in inputs]
    frames = ingest(paths, cfg)
    write_parquet(
        frames,
        output,
        {
            "contract": "frames",
            "dataset": cfg.name,
            "tick_ms": cfg.tick_ms,
            "units": UNITS,
            "calibration": {"offsets": cfg.calibration.offsets, "ty_correction": cfg.calibration.ty_correction},
            "frame": f"flange x towards the person, z up (recorded {cfg.frame})",
            "resampling": "causal as-of (latest sample at or before each tick)",
            "time_base": cfg.time_base,
            "sources": {p.name: sha256_file(p) for p in paths},
            **{
                key: {"file": Path(value).as_posix(), "sha256": sha256_file(value)}
                for key, value in (("annotations", cfg.annotations), ("trial_table", cfg.trial_table))
                if value
            },
        },
    )
    return frames
