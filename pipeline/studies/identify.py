"""The robot as it really behaved: servo lag and sensor noise identified from a real log (``pipeline identify``).

The simulated testbed (:mod:`pipeline.sim`, thesis sections 3.1–3.5) takes its x/y servo lag, sensor
noise, grip offset and motion vibration from the real kuka2016 log (DataRecord.txt; see
``pipeline/sim/config.py``, docs/calibration.md and the calibration table, :mod:`pipeline.studies.calibration`, for where each
value comes from). :func:`identify` estimates them
from the log's frames, the ticks of the real test split's windows left out; :func:`run` is the stage:
it writes ``robot_identification.json`` (the identified values, the ``sim:`` section they propose, the
re-simulation's values and the comparison) and ``table_robot_identification``;
:func:`identification_summary` says in one line what it found.

The stage in modules:

- :mod:`pipeline.studies.identify_results`: the estimators' settings (:class:`IdentifyConfig`) and results;
- :mod:`pipeline.studies.identify_log`: the log's per-trial arrays, the labelled windows cut from it;
- :mod:`pipeline.studies.identify_estimators`: rest noise, grip offset, force–velocity, servo lag, vibration;
- :mod:`pipeline.studies.identify_resim`: the identified robot simulated again in MuJoCo (``simulate_check``);
- :mod:`pipeline.studies.identify_table`: the comparison table and its notes.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import polars as pl

from pipeline.core.atomic import write_bytes_atomic
from pipeline.core.errors import TrialFormatError
from pipeline.core.fileio import read_parquet
from pipeline.core.tables import write_table
from pipeline.io.sequences import read_sequences
from pipeline.studies.identify_estimators import (
    _grip_offset,
    _motion_vibration,
    _pushes,
    _rest_noise,
    _servo_fit,
    _sideways,
    _sideways_model,
    _yaw,
)
from pipeline.studies.identify_log import REQUIRED_COLUMNS, LeaveOut, _check_frames, _tick_s, _trials, left_out_summary, windows_in_log
from pipeline.studies.identify_resim import simulate_check
from pipeline.studies.identify_results import IdentifyConfig, RobotIdentification, _plain
from pipeline.studies.identify_table import TOLERANCE, comparison_rows, comparison_table

log = logging.getLogger(__name__)


def identify(frames: pl.DataFrame, cfg: IdentifyConfig = IdentifyConfig(), leave_out: LeaveOut | None = None) -> RobotIdentification:
    """Rest noise, force–velocity relations and servo lags of the robot in ``frames``.

    Parameters
    ----------
    frames : polars.DataFrame
        The frames contract (DESIGN.md): ``trial_id, tick, t_s``, calibrated ``fx..tz`` (N, N·m,
        flange frame) and the flange pose ``x, y`` (m), ``yaw`` (rad) in the base frame, at a
        fixed tick (25 Hz). Optional ``predicted_*`` columns are tried as the robot's mode.
    cfg : IdentifyConfig
    leave_out : mapping of trial id to ticks, optional
        Ticks no estimator sees: the trial is cut there (:func:`~pipeline.studies.identify_log._trials`), e.g. the log
        rows that lie in windows of a held-out test split (:func:`~pipeline.studies.identify_log.windows_in_log`).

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


def run(
    frames_path: str | Path,
    out_json: str | Path,
    table_stem: str | Path | None,
    sim_check: bool = True,
    seed: int = 2016,
    cfg: IdentifyConfig = IdentifyConfig(),
    sim_cfg=None,
    real_sequences: str | Path | None = None,
) -> dict:
    """Identify from ``frames_path``; write ``out_json`` and (if ``table_stem``) the comparison table.

    The JSON carries the identified values, the proposed ``sim:`` overrides, the source hashes
    (the frames' ``sources`` metadata, and the original log's sha256 where the frames carry it)
    and, with ``sim_check``, the simulated values and the comparison. ``sim_cfg``: the simulator
    to compare (the workflow's ``sim:`` config); default: the identified values put into SimConfig().
    ``real_sequences``: labelled windows (``sequences.parquet``) that may have been cut from this log;
    the ticks of its test split's windows are left out of everything
    (:func:`~pipeline.studies.identify_log.windows_in_log`), and ``left_out`` in the JSON says how many.
    """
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
        log.info(
            "%s: %d test-split windows found in the log, %d ticks left out", real_sequences, found.count("test"), left_out["ticks_left_out"]
        )
    ident = identify(frames, cfg, leave_out)
    check = simulate_check(ident, frames, seed, cfg, sim_cfg, leave_out=leave_out) if sim_check else None
    hash_for_table = log_sha256 or next(iter(sources.values()))
    comparison = [
        {
            "quantity": name,
            "unit": unit,
            "real": real,
            "simulated": simulated,
            "within_25_percent": (
                None if real is None or simulated is None or not real else abs(simulated - real) <= TOLERANCE * abs(real)
            ),
        }
        for name, unit, real, simulated in comparison_rows(ident, check)
    ]
    document = _plain(
        {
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
        }
    )
    text = json.dumps(document, indent=2, sort_keys=True, ensure_ascii=False) + "\n"
    if table_stem is not None:
        write_table(comparison_table(ident, check, hash_for_table, left_out), table_stem)
    write_bytes_atomic(Path(out_json), text.encode("utf-8"))
    return document


def identification_summary(document: dict) -> str:
    """One line of what :func:`run` found: the proposed ``sim:`` overrides, the quantities whose
    re-simulation is outside 25 % of the real value, and how many ticks the test split left out."""
    failed = [c["quantity"] for c in document["comparison"] if c["within_25_percent"] is False]
    left = document["left_out"]
    left_text = f"; left out {left['ticks_left_out']} ticks of {left['windows_found'].get('test', 0)} test-split windows" if left else ""
    return f"proposed {json.dumps(document['proposed_sim_config'], sort_keys=True)}; outside 25 %: {failed or 'none'}{left_text}"
