"""The calibration table: sources per parameter, the recordings' values, and the train split only."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import polars as pl
import pytest

from pipeline.studies.calibration import Evidence, calibration_table, forearm_slope_from_windows, run
from pipeline.core.fileio import write_parquet
from pipeline.io.sequences import read_sequences
from pipeline.sim.config import SimConfig

FEATURES = ("ty", "tz", "fx")


def _identification(cfg: SimConfig, white_fx: float) -> dict:
    model = {
        "white_sd": [white_fx, *cfg.sensor.white_sd[1:]],
        "smooth_sd": list(cfg.sensor.smooth_sd),
        "smooth_tau_s": list(cfg.sensor.smooth_tau_s),
        "drift_sd": list(cfg.sensor.drift_sd),
        "drift_tau_s": 300.0,
    }
    return {
        "identification": {
            "rest": {"model": model, "unheld_model": None, "held_fz_n": 0.5, "unheld_fz_n": -9.3},
            "grip": {"offset_m": 0.0707},
            "servo_xy": {"lag_s": 0.2491},
        }
    }


def _sequences(path, slope: float, test_slope: float, rng) -> None:
    """Windows whose ty follows −slope · fx inside each window (train) and −test_slope · fx (test)."""
    rows = []
    for k in range(40):
        split = "train" if k < 30 else "test"
        fx = rng.normal(0, 2, 25).cumsum() * 0.3
        ty = -(slope if split == "train" else test_slope) * fx + rng.normal(0, 0.01, 25)
        for i in range(25):
            rows.append(
                {
                    "seq_id": k,
                    "trial_id": f"t{k}",
                    "condition": "pooled",
                    "intent": ("rotation", "translation")[k % 2],
                    "split": split,
                    "k": i,
                    "ty": ty[i],
                    "tz": 0.0,
                    "fx": fx[i],
                }
            )
    write_parquet(pl.DataFrame(rows), path, {"features": list(FEATURES), "window": 25})


def test_forearm_slope_is_the_within_window_coupling_less_the_grip_offset():
    rng = np.random.default_rng(3)
    fx = rng.normal(0, 1, (50, 25))
    ty = -(0.07 + 0.05 * 0.571) * fx + 0.3  # grip offset 7 cm, forearm slope 0.05, a constant lift
    windows = np.stack([ty, np.zeros_like(ty), fx], axis=-1)
    assert forearm_slope_from_windows(windows, FEATURES, 0.07, 0.571) == pytest.approx(0.05)


def test_rows_say_the_source_and_whether_the_recordings_agree(tmp_path):
    cfg = SimConfig()
    table = calibration_table(cfg, Evidence(_identification(cfg, cfg.sensor.white_sd[0]), None))
    rows = {row[0]: row for row in table.rows}
    assert rows["board.grip_offset_m"][3:] == ("0.0707", "yes")
    assert rows["person.weight_share"][3] == f"{9.8 / (2.0 * 9.81):.4g}" and rows["person.weight_share"][4] == "yes"
    assert "section 4.5" in rows["person.max_force_n"][2] and rows["person.max_force_n"][3] == ""
    assert rows["person.forearm_slope"][3] == ""  # no real windows given
    assert rows["person.along_board_share"][2].startswith("modelling choice")
    # a sensor value the log does not support is flagged
    off = calibration_table(cfg, Evidence(_identification(cfg, 5.0), None))
    assert {row[0]: row for row in off.rows}["sensor.white_sd[fx]"][3:] == ("5", "no")
    assert not any(row[3] for row in calibration_table(cfg, Evidence(None, None)).rows)


def test_the_rows_say_what_the_identification_left_out_of_the_log(tmp_path):
    cfg = SimConfig()
    every = _identification(cfg, cfg.sensor.white_sd[0])
    left = {
        **every,
        "left_out": {
            "ticks_left_out": 291,
            "moving_ticks_left_out": 247,
            "moving_ticks": 3298,
            "windows_found": {"test": 17, "train": 43},
            "windows_searched": {"test": 80, "train": 160},
        },
    }
    masked = calibration_table(cfg, Evidence(left, None))
    rows = {row[0]: row for row in masked.rows}
    assert "its ticks in real test-split windows left out (pipeline identify)" in rows["servo.lag_s"][2]
    assert any(
        note.startswith("17 of the real test split's 80 windows were cut from the DataRecord log") and "without those 291 ticks" in note
        for note in masked.notes
    )
    assert "in-sample" in rows["person.lift_sway, lift_sway_tau_s"][2] and "whole log" in rows["person.lift_sway, lift_sway_tau_s"][2]
    whole = calibration_table(cfg, Evidence(every, None))  # an identification that left nothing out says so
    assert "the real test split's windows included" in {row[0]: row for row in whole.rows}["servo.lag_s"][2]
    assert any("included (in-sample)" in note for note in whole.notes)
    bad = tmp_path / "ident.json"
    bad.write_text(json.dumps({**every, "left_out": {"ticks_left_out": "many"}}))
    from pipeline.core.errors import PipelineError

    with pytest.raises(PipelineError, match="ident.json: identification"):
        run(cfg, bad, None, tmp_path / "t")


def test_only_the_train_split_of_the_real_windows_is_read(tmp_path):
    rng = np.random.default_rng(7)
    cfg = SimConfig()
    slope = -(0.0707 + 0.06 * cfg.board.length_m)
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    _sequences(a, -slope, -slope, rng)
    _sequences(b, -slope, 50.0, np.random.default_rng(7))  # the test split poisoned
    cfg = dataclasses.replace(cfg, board=dataclasses.replace(cfg.board, grip_offset_m=0.0707))
    rows_a = {r[0]: r for r in calibration_table(cfg, Evidence(None, read_sequences(a))).rows}
    rows_b = {r[0]: r for r in calibration_table(cfg, Evidence(None, read_sequences(b))).rows}
    assert rows_a["person.forearm_slope"][3] == rows_b["person.forearm_slope"][3]
    assert float(rows_a["person.forearm_slope"][3]) == pytest.approx(0.06, abs=0.002)


def test_cli_writes_the_table_and_refuses_a_bad_identification(tmp_path):
    ident = tmp_path / "ident.json"
    ident.write_text(json.dumps(_identification(SimConfig(), SimConfig().sensor.white_sd[0])))
    stem = tmp_path / "t" / "table_sim_calibration"
    lift = tmp_path / "lift.json"
    lift.write_text(json.dumps({"moving_lift_n": 0.3456, "translation_lift_n": 2.5}))
    ok = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline",
            "calibration-table",
            "--sim-config",
            "{}",
            "--identification",
            str(ident),
            "--lift-fit",
            str(lift),
            "--table-stem",
            str(stem),
        ],
        capture_output=True,
        text=True,
    )
    assert ok.returncode == 0, ok.stderr
    assert all(stem.with_suffix(ext).exists() for ext in (".md", ".tex", ".csv"))
    assert "| person.moving_lift_n | 0.08–0.58 |" in stem.with_suffix(".md").read_text()
    assert "| 0.3456 | yes |" in stem.with_suffix(".md").read_text()  # the fitted centre, inside the range
    bad = tmp_path / "bad.json"
    bad.write_text('{"what": 1}')
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline",
            "calibration-table",
            "--sim-config",
            "{}",
            "--identification",
            str(bad),
            "--table-stem",
            str(tmp_path / "x"),
        ],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2 and str(bad) in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_run_reads_real_files_when_they_exist(tmp_path):
    table = run(SimConfig(), None, None, tmp_path / "table_sim_calibration")
    assert table.header[:3] == ("Parameter", "Value in use", "Source")


def test_the_grasp_is_read_off_the_windows_means():
    """Windows built from a known grasp: turning, mean Fx = 3.9 − 1.2 |mean Tz|; translating, flat at 3.9;
    Ty lower by 1.1 N·m in translation. The fit gives the shares back, and the Ty levels."""
    from pipeline.studies.calibration import grasp_from_windows, ty_levels

    rng = np.random.default_rng(5)
    lever, residual = 0.571, 2.9

    def windows(n, turning):
        tz = rng.choice([-1, 1], n)[:, None] * rng.uniform(2.0, 7.0, (n, 1)) + rng.normal(0, 0.3, (n, 25))
        push = np.abs(tz.mean(axis=1, keepdims=True))
        fx = (3.9 - 1.2 * push if turning else 3.9 + 0 * push) + rng.normal(0, 0.2, (n, 25))
        ty = (0.0 if turning else -1.1) + 0.1 * push + rng.normal(0, 0.05, (n, 25))
        return np.stack([ty, tz, fx], axis=-1)

    grasp = grasp_from_windows({"rotation": windows(400, True), "translation": windows(400, False)}, FEATURES, lever, residual)
    assert grasp.rotation_inward_share == pytest.approx(1.2 * lever, rel=0.03)
    assert grasp.moving_pull_n == pytest.approx(3.9 - residual, abs=0.05)
    # the level the hand's lift was fitted to: the median window mean Ty of each intent
    levels = ty_levels({"rotation": windows(400, True), "translation": windows(400, False)}, FEATURES)
    assert levels["translation"] - levels["rotation"] == pytest.approx(-1.1, abs=0.05)
    flat = np.zeros((5, 25, 3))
    assert np.isnan(grasp_from_windows({"rotation": flat, "translation": flat}, FEATURES, lever, residual).moving_pull_n)


def _level_windows(path, levels: dict[str, float]) -> None:
    """Train and test windows whose Ty sits at ``levels[intent]`` (a real file's contract)."""
    rows = []
    for k in range(24):
        intent, split = ("rotation", "translation")[k % 2], "train" if k < 18 else "test"
        for i in range(25):
            rows.append(
                {
                    "seq_id": k,
                    "trial_id": f"t{k}",
                    "condition": "pooled",
                    "intent": intent,
                    "split": split,
                    "k": i,
                    "ty": levels[intent] + 0.01 * ((i % 3) - 1),
                    "tz": 3.0,
                    "fx": 1.0,
                }
            )
    write_parquet(pl.DataFrame(rows), path, {"features": list(FEATURES), "window": 25})


def test_the_lift_fit_recovers_the_lifts_of_a_simulated_level(tmp_path):
    """Real windows at the Ty level the simulation itself gives with known lifts (moving 0.8 N, translating
    1.6 N): the fit, started from the values in use, finds those lifts again and reaches the level."""
    from pipeline.studies.lift_fit import _with_lifts, fit_lift, simulated_ty_levels

    base = SimConfig()
    cfg = dataclasses.replace(
        base, protocol=dataclasses.replace(base.protocol, subjects=("cal1",), train_trials_per_intent=1, train_attempts_per_trial=2)
    )
    known = simulated_ty_levels(_with_lifts(cfg, 0.8, 1.6, (0.25, 0.5)), 7, FEATURES, 25)
    assert known["translation"] < known["rotation"]  # the extra lift while translating lowers Ty
    _level_windows(tmp_path / "real.parquet", known)
    fit = fit_lift(cfg, read_sequences(tmp_path / "real.parquet"), 7)
    assert fit.target == pytest.approx(known, abs=0.02)
    assert fit.moving_lift_n == pytest.approx(0.8, abs=0.15)
    assert fit.translation_lift_n == pytest.approx(1.6, abs=0.25)
    assert fit.check == pytest.approx(known, abs=0.06)
    assert fit.per_moving["rotation"] < 0 and fit.per_translation < 0


def test_the_calibration_table_shows_the_lift_fit_and_refuses_a_bad_one(tmp_path):
    from pipeline.core.errors import PipelineError

    good = tmp_path / "lift.json"
    good.write_text(json.dumps({"moving_lift_n": 0.35, "translation_lift_n": 4.5}))
    rows = {r[0]: r for r in run(SimConfig(), None, None, tmp_path / "a", lift_fit=good).rows}
    assert rows["person.moving_lift_n"][3:] == ("0.35", "yes")  # inside 0.08–0.58
    assert rows["person.translation_lift_n"][3:] == ("4.5", "no")  # outside 2.28–3.28
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"moving_lift_n": "x"}))
    with pytest.raises(PipelineError, match="bad.json"):
        run(SimConfig(), None, None, tmp_path / "b", lift_fit=bad)


def test_fit_lift_verb_refuses_bad_arguments_in_one_line(tmp_path):
    base = [sys.executable, "-m", "pipeline", "fit-lift", "--sim-config", "{}", "--seed", "1", "--output", str(tmp_path / "f.json")]
    none = subprocess.run(base + ["--real-sequences", str(tmp_path / "missing.parquet")], capture_output=True, text=True)
    assert none.returncode != 0 and "missing.parquet" in none.stderr and len(none.stderr.strip().splitlines()) == 1
    _level_windows(tmp_path / "real.parquet", {"rotation": 0.0, "translation": -1.2})
    zero = subprocess.run(base + ["--real-sequences", str(tmp_path / "real.parquet"), "--subjects", "0"], capture_output=True, text=True)
    assert zero.returncode == 2 and "--subjects" in zero.stderr and len(zero.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "f.json").exists()


def test_a_lift_fit_that_leaves_the_valid_range_is_said_and_stops_nothing(tmp_path):
    """Real windows whose translation Ty sits 2 N·m above what the simulation gives: the fit would need a
    translation lift below 0 N. It records that range and "outside", simulates no check with it, and the
    verb and the calibration table go on, saying so (the fit is a diagnostic: nothing feeds it back)."""
    from pipeline.studies.lift_fit import _with_lifts, simulated_ty_levels

    base = SimConfig()
    cfg = dataclasses.replace(
        base, protocol=dataclasses.replace(base.protocol, subjects=("cal1",), train_trials_per_intent=1, train_attempts_per_trial=2)
    )
    p = base.person
    centres = (sum(p.moving_lift_n) / 2, sum(p.translation_lift_n) / 2)
    widths = ((p.moving_lift_n[1] - p.moving_lift_n[0]) / 2, (p.translation_lift_n[1] - p.translation_lift_n[0]) / 2)
    level = simulated_ty_levels(_with_lifts(cfg, *centres, widths), 7, FEATURES, 25)
    _level_windows(tmp_path / "real.parquet", {"rotation": level["rotation"], "translation": level["translation"] + 2.0})
    out = tmp_path / "lift.json"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline",
            "fit-lift",
            "--sim-config",
            "{}",
            "--seed",
            "7",
            "--subjects",
            "1",
            "--trials-per-intent",
            "1",
            "--real-sequences",
            str(tmp_path / "real.parquet"),
            "--output",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert "not simulated: translation_lift_n would leave the valid range" in result.stdout
    document = json.loads(out.read_text())
    assert document["outside"] == ["translation_lift_n"] and document["check"] is None
    low, high = document["proposed_ranges"]["translation_lift_n"]
    assert low < 0 and high - low == pytest.approx(2 * widths[1])
    rows = {r[0]: r for r in run(SimConfig(), None, None, tmp_path / "table", lift_fit=out).rows}
    assert rows["person.translation_lift_n"][4] == (f"no: the fitted range {low:.3g}–{high:.3g} N leaves the valid one (≥ 0 N)")
    assert rows["person.moving_lift_n"][4] in ("yes", "no")
