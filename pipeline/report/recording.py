"""Rerun recordings a reviewer scrubs through: one ``.rrd`` per trial and method (DESIGN.md stage 8).

Layout follows rerun's Python examples: :func:`write_recording` opens a ``RecordingStream``, calls
``save(path, default_blueprint=...)`` before logging anything (the blueprint, one nested expression,
is :func:`pipeline.report.recording_view.build_blueprint`), logs static things once and every time
series with ``send_columns`` (never ``rr.log`` per step), through helpers named after the entity
branch they fill (``log_board``, ``log_grips``, ``log_wrench``, ...). The default layout, the 3D
scene, its eye and the colours are in :mod:`pipeline.report.recording_view`; reading a file back in
:mod:`pipeline.report.recording_readback`.

What a recording holds
----------------------
Timelines: ``sim_time`` (duration, s, from the frames' ``t_s``: 0 at the trial's first wrench
sample) and ``tick`` (sequence, the 25 Hz tick). Rows that come from the trial's 100 Hz streams
carry the tick in force when they were sampled (``floor(t / 40 ms)``, causal like the frames), so
the 3D scene is also visible on the ``tick`` timeline. No ``log_time`` / ``log_tick`` timelines.

Entities (world frame = the robot's base frame, z up, metres)::

    /world                       ViewCoordinates (static)
    /world/board                 Transform3D of the board centre (100 Hz) + Boxes3D 0.571 x 0.089 x 0.050 m (static)
    /world/grip_robot            Points3D, R (the flange)          /world/grip_person   Points3D, H
    /world/force_robot           Arrows3D at R: calibrated sensed force (25 Hz), rotated by the flange yaw
    /world/force_person          Arrows3D at H: the person's force (simulation only, 100 Hz)
    /world/trail/grip_robot|person  LineStrips3D: the last TRAIL_S seconds of each grip's path (25 Hz, bold)
    /world/path/grip_robot|person   LineStrips3D: the whole path (static; thinner, and paler in colour)
    /wrench/fx|fy|tz|ty          Scalars (N, N·m, flange frame, calibrated; 25 Hz)
    /likelihood/rotation|translation  Scalars ln p(O | λ) (25 Hz; only when the method has one)
    /decision/predicted          Scalars 0 = translation, 1 = rotation (thesis figures 29–32)
    /decision/intent             Scalars, same code; rest/unknown are gaps (NaN)
    /decision/online_<name>      Scalars, a decision recorded on the robot (frames' ``predicted*`` columns), each its colour
    /mode                        Scalars 0 = translation, 0.5 = impedance, 1 = rotation
    /notes/not_recorded          TextDocument (static): the series above with nothing to draw, and why

A series with no value to draw in the whole trial (the real 2016 log: mode and intent ``unknown`` at
every tick) is not logged; :func:`not_recorded` names it, the note says so, and the blueprint shows the
note in the robot-mode slot (when the mode is missing) and says "intent not recorded" in the decision
view's name. The log-likelihood view is in the blueprint only when the method has finite likelihoods.

Arrows are drawn at FORCE_SCALE_M_PER_N (1 cm per N). Without ``object_pose`` (recorded trials)
the board is placed from the flange pose: R at one end, the board along the flange +x axis.
Trial metadata are recording properties (``trial``), plus the method and the source files
(``replay``); the recording name is ``<trial_id> · <method>``.

Determinism
-----------
The recording id is a UUIDv5 of the trial id and the method, and no wall-clock time is logged
(``send_properties=False`` drops the automatic start time; ``log_time`` is off). The *content* of
two writes of the same input is identical (entities, timelines, component values, properties,
blueprint layout); the *bytes* are not (random chunk, row and blueprint ids: see
:mod:`pipeline.report.recording_readback`, whose ``content_digest`` tests compare between two writes).
"""

from __future__ import annotations

import json
import logging
import uuid
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import polars as pl
import rerun as rr

from pipeline import __version__
from pipeline.core.catalog import TICK_NS
from pipeline.core.errors import TrialFormatError
from pipeline.core.fileio import atomic_path
from pipeline.io.mcap_trial import read_trial
from pipeline.core.trial import TrialData
from pipeline.report.recording_view import (
    BACKGROUND_3D,
    BOARD_SIZE_M,
    COLOR_BOARD,
    COLOR_DECISION,
    COLOR_INTENT,
    COLOR_MODE,
    COLOR_PERSON,
    COLOR_ROBOT,
    COLORS_ONLINE,
    NOTES_ENTITY,
    WRENCH_COLORS,
    WRENCH_UNITS,
    Scene,
    build_blueprint,
    scene_eye,
    scene_points,
)

if TYPE_CHECKING:
    from pipeline.core.config import DatasetConfig

log = logging.getLogger(__name__)

APPLICATION_ID = "comanip_intent"
FORCE_SCALE_M_PER_N = 0.01
TRAIL_S = 2.0
# Decision plot line widths (UI points), drawn in this order: intent, decisions on the robot, the
# replayed decision; each narrower than the one under it, so all show where they agree.
INTENT_WIDTH = 7.0
ONLINE_WIDTH = 4.0
# Line widths in UI points (constant on screen, whatever the eye's distance): the 2 s trail stands
# out, the whole path is a thin pale line under it.
TRAIL_RADIUS = rr.Radius.ui_points(2.5)
PATH_RADIUS = rr.Radius.ui_points(0.75)
PATH_TINT = 0.35  # the whole path's colour: this much of the grip's colour, the rest the 3D background

# Decision and intent code, as on the thesis figures' y axis.
DECISION_CODE = {"translation": 0.0, "rotation": 1.0}
MODE_CODE = {"translation": 0.0, "impedance": 0.5, "rotation": 1.0}

FRAMES_REQUIRED = ("trial_id", "tick", "t_s", "fx", "fy", "tz", "ty", "x", "y", "yaw", "mode", "intent")
PREDICTIONS_REQUIRED = ("method", "trial_id", "tick", "t_s", "predicted", "ll_rotation", "ll_translation")


def recording_id(trial_id: str, method: str | None) -> str:
    """Deterministic recording id: UUIDv5 of application, trial and method."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"{APPLICATION_ID}/{trial_id}/{method or ''}"))


def _rot_z(yaw: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.empty_like(vectors)
    out[:, 0] = c * vectors[:, 0] - s * vectors[:, 1]
    out[:, 1] = s * vectors[:, 0] + c * vectors[:, 1]
    out[:, 2] = vectors[:, 2]
    return out


def _robot_force_world(frames: pl.DataFrame) -> np.ndarray:
    """Calibrated sensed force, flange frame → world by the flange yaw."""
    sensed = np.column_stack(
        [frames["fx"].to_numpy(), frames["fy"].to_numpy(), frames["fz"].to_numpy() if "fz" in frames.columns else np.zeros(frames.height)]
    )
    return _rot_z(frames["yaw"].to_numpy(), sensed)


def _online_columns(frames: pl.DataFrame) -> list[str]:
    return sorted(c for c in frames.columns if c == "predicted" or c.startswith("predicted_"))


def _online_name(column: str) -> str:
    return column.removeprefix("predicted").removeprefix("_") or "robot"


def not_recorded(frames: pl.DataFrame) -> dict[str, str]:
    """Series with nothing to draw, and why: ``{"mode" | "intent" | "online_<name>": reason}``.

    A series is not drawn when no tick has a value of its code (intent: rotation/translation; mode:
    translation/impedance/rotation); the reason says whether every tick is ``unknown`` (not recorded)
    or the values present have no code (e.g. an intent of ``rest`` throughout).
    """
    out: dict[str, str] = {}
    checks = [("mode", "mode", MODE_CODE, "robot mode"), ("intent", "intent", DECISION_CODE, "intent")]
    checks += [
        (f"online_{_online_name(c)}", c, DECISION_CODE, f"decision on the robot ({_online_name(c)})") for c in _online_columns(frames)
    ]
    for key, column, code, label in checks:
        values = frames[column].cast(pl.String).to_list()
        if np.isfinite(_code(values, code)).any():
            continue
        present = sorted({v for v in values if v is not None and v != "unknown"})
        if not present:
            out[key] = f"{label}: not recorded (every tick 'unknown')"
        else:
            out[key] = f"{label}: nothing to plot (only {', '.join(present)})"
    return out


def has_likelihoods(predictions: pl.DataFrame | None) -> bool:
    """Whether the method's predictions carry any finite ln p(O | λ) (SwitchFunc has none)."""
    if predictions is None:
        return False
    return any(np.isfinite(predictions[f"ll_{k}"].cast(pl.Float64).fill_null(np.nan).to_numpy()).any() for k in ("rotation", "translation"))


def _index(t_ns: np.ndarray, t0_ns: int, ticks: np.ndarray | None = None) -> list[rr.TimeColumn]:
    """Both timelines for rows at ``t_ns``; ``ticks`` given for 25 Hz rows, else the tick in force."""
    offset = np.asarray(t_ns, dtype=np.int64) - t0_ns
    if ticks is None:
        ticks = np.floor_divide(offset, TICK_NS)
    return [
        rr.TimeColumn("sim_time", duration=offset.astype("timedelta64[ns]")),
        rr.TimeColumn("tick", sequence=np.asarray(ticks, dtype=np.int64)),
    ]


def _code(values: Iterable[str | None], code: dict[str, float]) -> np.ndarray:
    return np.array([code.get(v, np.nan) if v is not None else np.nan for v in values], dtype=np.float64)


# --------------------------------------------------------------------------------------------
# Logging helpers, one per entity branch


def log_world(rec: rr.RecordingStream) -> None:
    rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)


def log_board(rec: rr.RecordingStream, scene: Scene, t0_ns: int) -> None:
    half_sizes = [s / 2 for s in BOARD_SIZE_M]
    # No label: the box is plainly the board, and a label at its centre covers R's and H's when the eye
    # frames the whole scene.
    rec.log("/world/board", rr.Boxes3D(half_sizes=[half_sizes], colors=[COLOR_BOARD], fill_mode="solid"), static=True)
    rec.send_columns(
        "/world/board",
        indexes=_index(scene.board_t_ns, t0_ns),
        columns=rr.Transform3D.columns(translation=scene.board_centre, quaternion=scene.board_quaternion),
    )


def log_grips(rec: rr.RecordingStream, scene: Scene, t0_ns: int) -> None:
    for entity, t_ns, positions, color, label in (
        ("/world/grip_robot", scene.robot_t_ns, scene.robot, COLOR_ROBOT, "R (robot)"),
        ("/world/grip_person", scene.board_t_ns, scene.person, COLOR_PERSON, "H (person)"),
    ):
        rec.log(entity, rr.Points3D.from_fields(colors=[color], radii=[0.015], labels=[label], show_labels=True), static=True)
        rec.send_columns(entity, indexes=_index(t_ns, t0_ns), columns=rr.Points3D.columns(positions=positions))


def log_forces(
    rec: rr.RecordingStream, scene: Scene, trial: TrialData | None, frames: pl.DataFrame, tick_ns: np.ndarray, t0_ns: int
) -> None:
    """Sensed force at R (calibrated, flange frame → world by the flange yaw) and the person's at H."""
    world = _robot_force_world(frames)
    rec.log("/world/force_robot", rr.Arrows3D.from_fields(colors=[COLOR_ROBOT], radii=[0.004]), static=True)
    rec.send_columns(
        "/world/force_robot",
        indexes=_index(tick_ns, t0_ns, frames["tick"].to_numpy()),
        columns=rr.Arrows3D.columns(origins=scene.robot_at(tick_ns), vectors=FORCE_SCALE_M_PER_N * np.nan_to_num(world)),
    )
    if trial is None or trial.human_wrench is None or not len(trial.human_wrench):
        return
    human = trial.human_wrench
    rec.log("/world/force_person", rr.Arrows3D.from_fields(colors=[COLOR_PERSON], radii=[0.004]), static=True)
    rec.send_columns(
        "/world/force_person",
        indexes=_index(human.t_ns, t0_ns),
        columns=rr.Arrows3D.columns(origins=scene.person_at(human.t_ns), vectors=FORCE_SCALE_M_PER_N * human.force),
    )


def log_paths(rec: rr.RecordingStream, scene: Scene, ticks: np.ndarray, tick_ns: np.ndarray, t0_ns: int) -> None:
    """The whole path once (static; thin and pale) and, per tick, a trail of the last TRAIL_S seconds (bold).

    The viewer draws line strips opaque (an alpha is not blended), so the path's paleness is its colour
    mixed with the 3D background (PATH_TINT), and its width is a third of the trail's.
    """
    keep = max(1, int(round(TRAIL_S * 1e9 / TICK_NS)))
    starts = np.maximum(np.arange(len(tick_ns)) - keep + 1, 0)
    for name, positions_at, color in (("grip_robot", scene.robot_at, COLOR_ROBOT), ("grip_person", scene.person_at, COLOR_PERSON)):
        at_ticks = positions_at(tick_ns)
        rec.log(f"/world/path/{name}", rr.LineStrips3D([at_ticks], colors=[path_color(color)], radii=[PATH_RADIUS]), static=True)
        strips = [at_ticks[s : i + 1] for i, s in enumerate(starts)]
        rec.log(f"/world/trail/{name}", rr.LineStrips3D.from_fields(colors=[color], radii=[TRAIL_RADIUS]), static=True)
        rec.send_columns(f"/world/trail/{name}", indexes=_index(tick_ns, t0_ns, ticks), columns=rr.LineStrips3D.columns(strips=strips))


def path_color(color: tuple[int, ...]) -> tuple[int, int, int, int]:
    """The whole path's colour: PATH_TINT of ``color``, the rest BACKGROUND_3D; opaque."""
    return tuple(int(round(PATH_TINT * c + (1 - PATH_TINT) * b)) for c, b in zip(color[:3], BACKGROUND_3D)) + (255,)


def _send_series(
    rec: rr.RecordingStream,
    entity: str,
    index: list[rr.TimeColumn],
    values: np.ndarray,
    name: str,
    color: tuple[int, ...],
    width: float = 1.5,
) -> None:
    rec.log(entity, rr.SeriesLines(colors=[color], names=[name], widths=[width]), static=True)
    rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=values))


def log_wrench(rec: rr.RecordingStream, frames: pl.DataFrame, index: list[rr.TimeColumn]) -> None:
    for axis in ("fx", "fy", "tz", "ty"):
        _send_series(
            rec,
            f"/wrench/{axis}",
            index,
            frames[axis].to_numpy().astype(np.float64),
            f"{axis.capitalize()} ({WRENCH_UNITS[axis]})",
            WRENCH_COLORS[axis],
        )


def log_likelihoods(rec: rr.RecordingStream, predictions: pl.DataFrame, t0_ns: int) -> bool:
    """ln p(O | λ_R) and ln p(O | λ_T); nothing when the method has no likelihood (all NaN)."""
    if not has_likelihoods(predictions):
        return False
    ll = {k: predictions[f"ll_{k}"].cast(pl.Float64).fill_null(np.nan).to_numpy() for k in ("rotation", "translation")}
    index = _index(_tick_ns(predictions, t0_ns), t0_ns, predictions["tick"].to_numpy())
    _send_series(rec, "/likelihood/rotation", index, ll["rotation"], "ln p(O | λ_R)", COLOR_PERSON)
    _send_series(rec, "/likelihood/translation", index, ll["translation"], "ln p(O | λ_T)", COLOR_ROBOT)
    return True


def online_colors(frames: pl.DataFrame) -> dict[str, tuple[int, ...]]:
    """One colour per online decision column (``predicted*``), in the order of their names."""
    return {c: COLORS_ONLINE[i % len(COLORS_ONLINE)] for i, c in enumerate(_online_columns(frames))}


def log_decisions(
    rec: rr.RecordingStream,
    frames: pl.DataFrame,
    index: list[rr.TimeColumn],
    predictions: pl.DataFrame | None,
    method: str | None,
    t0_ns: int,
    missing: dict[str, str] | None = None,
) -> None:
    """Intent, the method's decision and each online decision; series in ``missing`` are not logged."""
    missing = missing or {}
    if "intent" not in missing:
        intent = frames["intent"].cast(pl.String).to_list()
        _send_series(rec, "/decision/intent", index, _code(intent, DECISION_CODE), "intent", COLOR_INTENT, INTENT_WIDTH)
    if predictions is not None:
        p_index = _index(_tick_ns(predictions, t0_ns), t0_ns, predictions["tick"].to_numpy())
        _send_series(
            rec,
            "/decision/predicted",
            p_index,
            _code(predictions["predicted"].cast(pl.String).to_list(), DECISION_CODE),
            f"decision ({method})",
            COLOR_DECISION,
        )
    for column, color in online_colors(frames).items():
        name = _online_name(column)
        if f"online_{name}" in missing:
            continue
        # Wider than the replayed decision drawn over it: where the two agree (the closed loop's own
        # recognizer) the online line shows on both sides of the replayed one instead of under it.
        _send_series(
            rec,
            f"/decision/online_{name}",
            index,
            _code(frames[column].cast(pl.String).to_list(), DECISION_CODE),
            f"decision on the robot ({name})",
            color,
            ONLINE_WIDTH,
        )


def log_mode(rec: rr.RecordingStream, frames: pl.DataFrame, index: list[rr.TimeColumn], missing: dict[str, str] | None = None) -> None:
    if "mode" in (missing or {}):
        return
    _send_series(rec, "/mode", index, _code(frames["mode"].cast(pl.String).to_list(), MODE_CODE), "robot mode", COLOR_MODE, 2.0)


def log_notes(rec: rr.RecordingStream, missing: dict[str, str]) -> None:
    """A static note naming each series that is not drawn and why (nothing when every series is)."""
    if not missing:
        return
    lines = ["**Not recorded in this trial**, so not drawn:", ""] + [f"- {missing[k]}" for k in sorted(missing)]
    rec.log(NOTES_ENTITY, rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), static=True)


def _tick_ns(table: pl.DataFrame, t0_ns: int) -> np.ndarray:
    return t0_ns + np.round(table["t_s"].to_numpy() * 1e9).astype(np.int64)


# --------------------------------------------------------------------------------------------
# Checks and the recording itself


def _check_frames(frames: pl.DataFrame, where: str) -> None:
    missing = [c for c in FRAMES_REQUIRED if c not in frames.columns]
    if missing:
        raise ValueError(f"{where}: frames lack column(s) {missing} of the frames contract")
    if frames.height == 0:
        raise ValueError(f"{where}: frames has no rows")
    if frames["trial_id"].n_unique() != 1:
        raise ValueError(f"{where}: frames must hold one trial (got {frames['trial_id'].unique().sort().to_list()})")
    if (frames["tick"].diff().drop_nulls() <= 0).any():
        raise ValueError(f"{where}: frames.tick must increase")


def _check_predictions(predictions: pl.DataFrame, trial_id: str, method: str | None, where: str) -> None:
    missing = [c for c in PREDICTIONS_REQUIRED if c not in predictions.columns]
    if missing:
        raise ValueError(f"{where}: predictions lack column(s) {missing} of the predictions contract")
    if method is None:
        raise ValueError(f"{where}: predictions given without a method name")
    if predictions.height == 0:
        raise ValueError(f"{where}: no predictions for method {method!r}, trial {trial_id!r}")
    for column, expected in (("method", method), ("trial_id", trial_id)):
        found = predictions[column].cast(pl.String).unique().to_list()
        if found != [expected]:
            raise ValueError(f"{where}: predictions.{column} must be {expected!r} only (got {sorted(map(str, found))})")
    wrong = set(predictions["predicted"].cast(pl.String).drop_nulls().unique().to_list()) - set(DECISION_CODE)
    if wrong:
        raise ValueError(f"{where}: predictions.predicted must be among {sorted(DECISION_CODE)} (got {sorted(wrong)})")
    if (predictions["tick"].diff().drop_nulls() <= 0).any():
        raise ValueError(f"{where}: predictions.tick must increase")


def write_recording(
    path: str | Path,
    trial: TrialData | None,
    frames: pl.DataFrame,
    predictions: pl.DataFrame | None = None,
    method: str | None = None,
    application_id: str = APPLICATION_ID,
    sources: dict[str, str] | None = None,
) -> Path:
    """Write one trial (and optionally one method's replay of it) as a ``.rrd`` file, atomically.

    Parameters
    ----------
    path : the ``.rrd`` to write; a temporary file beside it is renamed over it at the end.
    trial : the MCAP trial (100 Hz flange pose, and in simulation ``object_pose`` and ``human_wrench``);
        ``None`` draws the scene from the frames' x, y, yaw alone.
    frames : this trial's rows of the frames contract, shape (n_ticks, ...), one row per 40 ms tick.
    predictions : this trial's rows of the predictions contract for ``method`` (or ``None``).
    method : the recognizer's name (part of the recording id and name).
    sources : file name → description (e.g. a hash) stored in the ``replay`` property.

    Returns the path written.
    """
    path = Path(path)
    _check_frames(frames, str(path))
    frames = frames.sort("tick")
    trial_id = str(frames["trial_id"][0])
    if trial is not None and (trial.metadata.get("trial_id") or trial_id) != trial_id:
        raise ValueError(f"{path}: trial metadata trial_id {trial.metadata['trial_id']!r} != frames' {trial_id!r}")
    if predictions is not None:
        _check_predictions(predictions, trial_id, method, str(path))
        predictions = predictions.sort("tick")
    if trial is not None and len(trial.wrench):
        t0_ns = int(trial.wrench.t_ns[0])  # the frames' t_s = 0 (ingest: grid starts at the first wrench sample)
    else:
        t0_ns = 0
    metadata = (
        dict(trial.metadata)
        if trial is not None
        else {c: str(frames[c][0]) for c in frames.columns if frames[c].dtype == pl.String and frames[c].n_unique() == 1}
    )

    ticks = frames["tick"].to_numpy()
    tick_ns = _tick_ns(frames, t0_ns)
    index = _index(tick_ns, t0_ns, ticks)
    scene = Scene(trial, frames, t0_ns)
    at_robot = scene.robot_at(tick_ns)
    arrows = [(at_robot, at_robot + FORCE_SCALE_M_PER_N * np.nan_to_num(_robot_force_world(frames)))]
    if trial is not None and trial.human_wrench is not None and len(trial.human_wrench):
        at_person = scene.person_at(trial.human_wrench.t_ns)
        arrows.append((at_person, at_person + FORCE_SCALE_M_PER_N * trial.human_wrench.force))
    eye = scene_eye(scene_points(scene, arrows))
    missing = not_recorded(frames)
    with_likelihoods = has_likelihoods(predictions)

    rec = rr.RecordingStream(application_id, recording_id=recording_id(trial_id, method), send_properties=False)
    rec.set_log_time_enabled(False)  # wall clock: would make every file differ
    rec.set_log_tick_enabled(False)
    with atomic_path(path) as tmp:
        try:
            rec.save(
                tmp,
                default_blueprint=build_blueprint(
                    f"{trial_id}" + (f" · {method}" if method else ""), with_likelihoods=with_likelihoods, eye=eye, not_recorded=missing
                ),
            )
            rec.send_recording_name(f"{trial_id} · {method}" if method else trial_id)
            rec.send_property("trial", rr.AnyValues(**{k: metadata[k] for k in sorted(metadata)}))
            rec.send_property(
                "replay",
                rr.AnyValues(
                    method=method or "",
                    pipeline_version=__version__,
                    n_ticks=frames.height,
                    sources=json.dumps(sources or {}, sort_keys=True),
                    force_scale_m_per_n=FORCE_SCALE_M_PER_N,
                    scene_source="object_pose" if trial is not None and trial.object_pose is not None else "flange pose",
                    not_recorded=json.dumps(missing, sort_keys=True),
                ),
            )

            log_world(rec)
            log_board(rec, scene, t0_ns)
            log_grips(rec, scene, t0_ns)
            log_forces(rec, scene, trial, frames, tick_ns, t0_ns)
            log_paths(rec, scene, ticks, tick_ns, t0_ns)
            log_wrench(rec, frames, index)
            if predictions is not None:
                log_likelihoods(rec, predictions, t0_ns)
            log_decisions(rec, frames, index, predictions, method, t0_ns, missing)
            log_mode(rec, frames, index, missing)
            log_notes(rec, missing)
            rec.flush()
        finally:
            # Closes the file sink (writes the footer) before the rename.
            rec.disconnect()
    return path


# --------------------------------------------------------------------------------------------
# The edge: files in, one .rrd per trial out


def run(
    mcap_paths: Sequence[str | Path],
    frames_path: str | Path,
    predictions_path: str | Path | None,
    out_dir: str | Path,
    method: str | None,
    dataset: "DatasetConfig | None" = None,
) -> list[Path]:
    """One ``<out_dir>/<trial_id>.rrd`` per MCAP trial; one method per call (give each method its own folder).

    Every trial must have frames, and predictions of ``method`` when ``predictions_path`` is given.
    ``dataset``: a recorded dataset's config, whose topics, time base, ``trial_metadata`` and trial table
    the trials are read with, as the ingest read them (None: the contract's topics, metadata records).
    """
    from pipeline.core.fileio import read_parquet, sha256_file
    from pipeline.io.recorded import default_metadata, read_trial_table, trial_id_of

    topics = dataset.topics if dataset is not None else None
    table = read_trial_table(dataset.trial_table) if dataset is not None and dataset.trial_table else {}

    frames_all, _ = read_parquet(frames_path, FRAMES_REQUIRED)
    predictions_all = None
    if predictions_path is not None:
        predictions_all, _ = read_parquet(predictions_path, PREDICTIONS_REQUIRED)
        if method is None:
            raise TrialFormatError(predictions_path, "method", "expected --method with a predictions file, got none")
        predictions_all = predictions_all.filter(pl.col("method").cast(pl.String) == method)
        if predictions_all.height == 0:
            raise TrialFormatError(predictions_path, "method", f"expected rows of method {method!r}, got none")

    out_dir = Path(out_dir)
    written = []
    # Split once and hash once: a filter and a hash of the whole file per trial made the cost per
    # trial grow with the campaign (2.4x from 100 to 1,000 trials).
    frames_by_trial = frames_all.partition_by("trial_id", as_dict=True, maintain_order=True)
    predictions_by_trial = (
        predictions_all.partition_by("trial_id", as_dict=True, maintain_order=True) if predictions_all is not None else {}
    )
    shared_sources = {Path(frames_path).name: sha256_file(frames_path)}
    if predictions_path is not None:
        shared_sources[Path(predictions_path).name] = sha256_file(predictions_path)
    for mcap_path in map(Path, mcap_paths):
        # the trial read as the ingest read it: the same topics, time base and metadata sources
        trial = read_trial(
            mcap_path,
            topics,
            required=("wrench", "pose"),
            default_metadata=default_metadata(dataset.trial_metadata, table, mcap_path) if dataset else {},
            time_base=dataset.time_base if dataset else "log_time",
            default_trial_id=trial_id_of(mcap_path),
        )
        trial_id = trial.metadata.get("trial_id") or trial_id_of(mcap_path)
        frames = frames_by_trial.get((trial_id,))
        if frames is None:
            raise TrialFormatError(frames_path, "trial_id", f"expected rows of trial {trial_id!r} ({mcap_path.name}), got none")
        predictions = None
        sources = {mcap_path.name: sha256_file(mcap_path), **shared_sources}
        if predictions_all is not None:
            predictions = predictions_by_trial.get((trial_id,))
            if predictions is None:
                raise TrialFormatError(predictions_path, "trial_id", f"expected predictions of {method!r} for trial {trial_id!r}, got none")
        try:
            out = write_recording(out_dir / f"{trial_id}.rrd", trial, frames, predictions, method, sources=sources)
        except ValueError as exc:
            raise TrialFormatError(mcap_path, "recording", str(exc)) from None
        log.info("%s: %d ticks", out, frames.height)
        written.append(out)
    return written
