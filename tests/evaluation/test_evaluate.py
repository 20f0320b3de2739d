"""A small closed-loop run end to end: recognizer in the simulator's loop → MCAP → ingest → replay → metrics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from pipeline.core.config import DatasetConfig
from pipeline.core.errors import PipelineError
from pipeline.recognize.factory import (
    RecognizerConfig,
    fit_switchfunc,
    load_recognizer,
    read_switchfunc,
    run_fit_switchfunc,
    switchfunc_note,
    write_switchfunc,
)
from pipeline.evaluation.evaluate import measured_speeds, run_evaluate, trial_metrics_table
from pipeline.sim.closed_loop import run_closed_loop
from pipeline.core.fileio import write_parquet
from pipeline.recognize.replay import run_replay
from pipeline.evaluation.stats import welch
from pipeline.io.ingest import run as ingest
from pipeline.models.model_file import HmmModel, HmmParams, TrainingRecord, json_sha256, write_model
from pipeline.recognize.recognizers import SwitchFuncParams
from pipeline.sim.config import sim_config_from_dict

SIM_DATASET = {"calibration": {"offsets": {"fx": -3.6, "fy": 3.0, "fz": -14.5}, "ty_correction": "running2hmms"}}


def _model(rng, intent, mean):
    n = 2
    params = HmmParams(
        np.full(n, 0.5),
        np.full((n, n), 0.5),
        np.array(mean, float) + rng.normal(scale=0.1, size=(n, 3)),
        np.tile(np.eye(3) * 4.0, (n, 1, 1)),
    )
    record = TrainingRecord("0" * 64, 1, 0.0, 0, 1, True, {}, json_sha256({}))
    return HmmModel(params, ("ty", "tz", "fx"), 25, intent, ("rotation", "translation"), "2HMMs_RotTra", record)


def _cv_models(rng, folder: Path) -> None:
    """2HMMs_CV's files: models on ty, tz, fx and their tick-to-tick changes, and a threshold rule."""
    from pipeline.core.atomic import write_bytes_atomic
    from pipeline.recognize.recognizers import LikelihoodRule, rule_to_bytes

    n, features = 2, ("ty", "tz", "fx", "d_ty", "d_tz", "d_fx")
    for intent, mean in (("rotation", [0.0, 2.0, 0.0]), ("translation", [0.0, 0.0, -3.0])):
        means = np.concatenate([np.array(mean, float) + rng.normal(scale=0.1, size=(n, 3)), np.zeros((n, 3))], axis=1)
        params = HmmParams(np.full(n, 0.5), np.full((n, n), 0.5), means, np.tile(np.diag([4.0] * 3 + [0.5] * 3), (n, 1, 1)))
        record = TrainingRecord("0" * 64, 1, 0.0, 0, 1, True, {}, json_sha256({}))
        write_model(HmmModel(params, features, 20, intent, ("rotation", "translation"), "2HMMs_CV", record), folder / f"{intent}.json")
    write_bytes_atomic(folder / "rule.json", rule_to_bytes(LikelihoodRule("threshold", threshold=0.02), "2HMMs_CV", 20))


@pytest.mark.slow
@pytest.mark.parametrize("method", ["2HMMs_RotTra", "SwitchFunc", "2HMMs_CV"])
def test_closed_loop_trial_end_to_end(tmp_path, rng, seed, method):
    models = tmp_path / "models" / method
    # Hand-made models: rotation expects torque about z, translation a pull along x.
    if method == "2HMMs_CV":
        _cv_models(rng, models)
    else:
        write_model(_model(rng, "rotation", [0.0, 2.0, 0.0]), tmp_path / "models" / "2HMMs_RotTra" / "rotation.json")
        write_model(_model(rng, "translation", [0.0, 0.0, -3.0]), tmp_path / "models" / "2HMMs_RotTra" / "translation.json")
    write_switchfunc(SwitchFuncParams(f0=4.0, delta=3.0, mu=5.5, sigma=3.0), tmp_path / "sf.json", "test")
    switchfunc = read_switchfunc(tmp_path / "sf.json")
    dataset = DatasetConfig.from_dict("sim", SIM_DATASET)
    rec_cfg = RecognizerConfig()
    cfg = sim_config_from_dict({})
    out = tmp_path / "raw" / method
    paths = run_closed_loop(
        "eval_combined", method, out, cfg, seed, dataset, tmp_path / "models", rec_cfg, switchfunc, trial_ids=["eval_combined_00"]
    )
    assert [p.name for p in paths] == ["eval_combined_00.mcap"]
    frames = ingest(paths, tmp_path / "frames.parquet", dataset)
    assert (frames["predicted_" + method].is_not_null()).all()
    predictions = run_replay(
        [tmp_path / "frames.parquet"],
        tmp_path / "pred.parquet",
        [load_recognizer(method, models if method != "SwitchFunc" else None, rec_cfg, switchfunc)],
    )
    # The recognizer in the loop (streaming, on raw samples calibrated by the hook) and the
    # offline replay (batch, on the ingested frames) must decide the same at every tick.
    assert predictions["recorded"].null_count() == 0
    assert (predictions["predicted"] == predictions["recorded"]).all()
    assert (predictions["predicted"] == frames["mode"].cast(pl.String)).all()
    # (With these crude models the person may give up before the rotation part: that is physics.)
    assert "translation" in set(predictions["truth"])
    metrics = run_evaluate(
        [tmp_path / "pred.parquet"], [tmp_path / "frames.parquet"], tmp_path / "m.parquet", tmp_path / "l.parquet", tmp_path / "t.parquet"
    )
    row = metrics.row(0, named=True)
    # a run lasts at least until the person gives up: patience is 2.5 s or more without progress
    assert row["task"] == "COMBINED" and row["method"] == method and 0 <= row["accuracy"] <= 1 and row["run_time_s"] > 2
    latencies = pl.read_parquet(tmp_path / "l.parquet")
    assert latencies["intent"][0] == "translation" and latencies.height == len(set(latencies["intent"]))


def test_switchfunc_fit_uses_labelled_ticks_only():
    frames = pl.DataFrame(
        {"intent": ["rest", "rotation", "translation", "rest"], "fx": [100.0, 3.0, 0.0, 100.0], "fy": [0.0, 4.0, 10.0, 0.0]}
    )
    p = fit_switchfunc(frames)
    assert p.mu == pytest.approx(7.5) and p.sigma == pytest.approx(np.std([5.0, 10.0], ddof=1))


def test_measured_speeds_per_task():
    t = np.arange(10) * 0.04
    frames = pl.DataFrame(
        {
            "trial_id": ["r"] * 10 + ["t"] * 10,
            "tick": list(range(10)) * 2,
            "t_s": list(t) * 2,
            "intent": ["rotation"] * 10 + ["translation"] * 10,
            "task": ["ROTATION"] * 10 + ["TRANSLATION"] * 10,
            "speed": ["fast"] * 10 + ["slow"] * 10,
            "yaw": list(np.linspace(0, 0.36, 10)) + [0.0] * 10,
            "x": [0.0] * 10 + list(np.linspace(0, 0.04, 10)),
            "y": [0.0] * 20,
        }
    )
    speeds = measured_speeds(frames).sort("trial_id")
    assert speeds["speed"].to_list() == pytest.approx([0.36 / 0.4, 0.04 / 0.4])
    assert speeds["setting"].to_list() == ["fast", "slow"]


def test_measured_speeds_one_per_run_not_per_trial_id():
    # Two methods ran the same trial id in the closed loop: 0.10 m and 0.02 m in 0.4 s. The old
    # grouping by trial id merged them into one pseudo-trial (0.02 m from first to last tick).
    t = np.arange(10) * 0.04
    x = list(np.linspace(0, 0.10, 10)) + list(np.linspace(0, 0.02, 10))
    frames = pl.DataFrame(
        {
            "trial_id": ["t"] * 20,
            "meta_recognizer": ["4HMMs"] * 10 + ["SwitchFunc"] * 10,
            "tick": list(range(10)) * 2,
            "t_s": list(t) * 2,
            "intent": ["translation"] * 20,
            "task": ["TRANSLATION"] * 20,
            "speed": ["self_selected"] * 20,
            "meta_end_reason": ["path_done"] * 10 + ["patience"] * 10,
            "yaw": [0.0] * 20,
            "x": x,
            "y": [0.0] * 20,
        }
    )
    speeds = measured_speeds(frames).sort("recognizer")
    assert speeds.height == 2
    assert speeds["speed"].to_list() == pytest.approx([0.10 / 0.4, 0.02 / 0.4])
    assert speeds["ended"].to_list() == ["completed", "abandoned"]


R, T, S = "rotation", "translation", "rest"


def _recording(trial_id, recognizer, intent, end_reason, task="COMBINED", ceiling=None):
    n = len(intent)
    frame = {
        "trial_id": [trial_id] * n,
        "tick": list(range(n)),
        "t_s": [1.0 + 0.04 * k for k in range(n)],
        "intent": intent,
        "task": [task] * n,
        "speed": ["self_selected"] * n,
        "meta_recognizer": [recognizer] * n,
        "mode": ["rotation"] * n,
        **{axis: [0.0] * n for axis in ("fx", "fy", "fz", "tx", "ty", "tz")},
    }
    if end_reason is not None:
        frame["meta_end_reason"] = [end_reason] * n
    if ceiling is not None:
        frame["meta_force_ceiling"] = [ceiling] * n
    return pl.DataFrame(frame)


def _predictions(method, trial_id, intent, decided):
    n = len(intent)
    return pl.DataFrame(
        {
            "method": [method] * n,
            "trial_id": [trial_id] * n,
            "tick": list(range(n)),
            "t_s": [1.0 + 0.04 * k for k in range(n)],
            "predicted": decided,
            "truth": intent,
        }
    )


def test_trial_metrics_table_says_how_each_run_ended():
    # The same trial id run by two methods: 4HMMs completes it, with SwitchFunc the person gives up.
    done = [S] * 2 + [T] * 6 + [R] * 6 + [S] * 2
    gave_up = [S] * 2 + [T] * 4 + [S] * 10
    frames = pl.concat(
        [
            _recording("c0", "4HMMs", done, "path_done", ceiling=""),
            _recording("c0", "SwitchFunc", gave_up, "patience", ceiling="rotation:11.067"),
        ]
    )
    predictions = pl.concat(
        [_predictions("4HMMs", "c0", done, [R] * 2 + [T] * 6 + [R] * 8), _predictions("SwitchFunc", "c0", gave_up, [R] * 16)]
    )
    metrics, changes = trial_metrics_table(predictions, frames)
    rows = {r["method"]: r for r in metrics.iter_rows(named=True)}
    assert rows["4HMMs"]["ended"] == "completed" and np.isnan(rows["4HMMs"]["stopped_at_s"])
    assert rows["SwitchFunc"]["ended"] == "abandoned"
    assert rows["SwitchFunc"]["stopped_at_s"] == pytest.approx(1.0 + 6 * 0.04)  # intent rest from tick 6
    assert rows["SwitchFunc"]["run_time_s"] == pytest.approx(0.16)
    assert (rows["4HMMs"]["force_ceiling"], rows["SwitchFunc"]["force_ceiling"]) == ("", "rotation:11.067")
    assert changes.filter(pl.col("method") == "4HMMs")["change_needed"].to_list() == [True, True]
    # a recording without an end reason (real data) counts as completed
    metrics, _ = trial_metrics_table(_predictions("4HMMs", "k", done, [T] * 16), _recording("k", "x", done, None))
    assert metrics["ended"].to_list() == ["completed"] and metrics["force_ceiling"].to_list() == [""]
    # two recordings of a trial id and none by the method: refused, not guessed
    with pytest.raises(PipelineError, match="expected one recording of trial 'c0' by '2HMMs_RotTra'"):
        trial_metrics_table(_predictions("2HMMs_RotTra", "c0", done, [T] * 16), frames)


def test_tests_leave_abandoned_trials_out(tmp_path):
    # SwitchFunc: every COMBINED trial abandoned early, 0 switches; 4HMMs completes with 1–3 switches.
    # Scored as ordinary trials, Welch called SwitchFunc's 0.00 ± 0.00 significantly fewer switches.
    frames, predictions = [], []
    for k in range(4):
        done = [S] * 2 + [T] * 8 + [R] * 8 + [S] * 2
        decided = [R] * 2 + [T] * (8 + k % 2) + [R] * (10 - k % 2)
        if k % 2:
            decided[12] = T  # one more pair of switches in odd trials
        gave_up = [S] * 2 + [T] * 5 + [S] * 13
        frames += [_recording(f"c{k}", "4HMMs", done, "path_done"), _recording(f"c{k}", "SwitchFunc", gave_up, "patience")]
        predictions += [_predictions("4HMMs", f"c{k}", done, decided), _predictions("SwitchFunc", f"c{k}", gave_up, [R] * 20)]
    paths = {}
    for name, frame in (("frames", pl.concat(frames)), ("predictions", pl.concat(predictions))):
        paths[name] = tmp_path / f"{name}.parquet"
        write_parquet(frame, paths[name], {})
    metrics = run_evaluate(
        [paths["predictions"]], [paths["frames"]], tmp_path / "m.parquet", tmp_path / "l.parquet", tmp_path / "t.parquet"
    )
    assert metrics.filter(pl.col("method") == "SwitchFunc")["n_switches"].to_list() == [0, 0, 0, 0]
    assert metrics.filter(pl.col("method") == "4HMMs")["n_switches"].to_list() == [1, 3, 1, 3]
    assert welch([1, 3, 1, 3], [0, 0, 0, 0])[1] < 0.05  # what the old all-trials test reported
    tests = pl.read_parquet(tmp_path / "t.parquet").filter((pl.col("metric") == "n_switches") & (pl.col("task") == "COMBINED"))
    row = tests.row(0, named=True)
    assert (row["method_a"], row["method_b"], row["n_a"], row["n_b"], row["n_pairs"]) == ("4HMMs", "SwitchFunc", 4, 0, 0)
    assert np.isnan(row["p"]) and not row["significant"]
    latencies = pl.read_parquet(tmp_path / "l.parquet")
    assert "change_needed" in latencies.columns


def test_switchfunc_file_records_campaigns_and_the_note_states_them(tmp_path):
    paths = []
    for campaign, (fx, fy) in (("train_rotation", ([3.0, 0.0], [4.0, 6.0])), ("train_translation", ([8.0, 0.0], [6.0, 12.0]))):
        frame = pl.DataFrame(
            {
                "trial_id": ["a", "a"],
                "tick": [0, 1],
                "t_s": [0.0, 0.04],
                "fx": fx,
                "fy": fy,
                "fz": [0.0] * 2,
                "tx": [0.0] * 2,
                "ty": [0.0] * 2,
                "tz": [0.0] * 2,
                "intent": ["rotation", "translation"],
                "mode": ["rotation"] * 2,
            }
        )
        path = tmp_path / campaign / "frames.parquet"
        write_parquet(frame, path, {})
        paths.append(path)
    params = run_fit_switchfunc(paths, tmp_path / "params.json")
    magnitudes = [5.0, 6.0, 10.0, 12.0]
    assert params.mu == pytest.approx(np.mean(magnitudes)) and params.sigma == pytest.approx(np.std(magnitudes, ddof=1))
    body = json.loads((tmp_path / "params.json").read_text())
    assert body["campaigns"] == ["train_rotation", "train_translation"] and body["n_ticks"] == 4
    note = switchfunc_note(tmp_path / "params.json")
    assert f"f0 = μ − σ/2 = {params.f0:.2f} N" in note and f"δ = σ = {params.delta:.2f} N" in note
    assert f"μ = {params.mu:.2f} N" in note and "4 labelled (non-rest) ticks of train_rotation, train_translation" in note


def test_switchfunc_campaigns_are_config_validated():
    import yaml

    from pipeline.core.config import validate_config
    from pipeline.core.errors import ConfigError

    root = Path(__file__).resolve().parents[2]
    schema = root / "workflow" / "schemas" / "config.schema.yaml"
    config = yaml.safe_load((root / "workflow" / "config.yaml").read_text())
    assert config["recognizers"]["switchfunc"]["campaigns"] == ["train_rotation", "train_translation"]
    validate_config(config, schema)
    config["recognizers"]["switchfunc"]["campaigns"] = ["eval_rotation"]
    with pytest.raises(ConfigError, match="recognizers.switchfunc.campaigns.0"):
        validate_config(config, schema)
    config["recognizers"]["switchfunc"]["campaigns"] = []
    with pytest.raises(ConfigError, match="recognizers.switchfunc.campaigns"):
        validate_config(config, schema)


@pytest.mark.slow
def test_a_trial_the_simulators_cap_stopped_is_timed_out(tmp_path, seed, monkeypatch):
    # A real MuJoCo ROTATION trial whose duration cap is set below what the turn takes (180° at the
    # person's speed takes several seconds): the recording stops mid-turn, the attempt gets no end
    # reason, and the metrics must say timed_out at the cap, never completed.
    from pipeline.io.mcap_writer import write_trial
    from pipeline.sim import campaign

    cap_s = 4.0
    monkeypatch.setattr(campaign, "_max_duration", lambda spec, cfg: cap_s)
    cfg = sim_config_from_dict({})
    spec = campaign.trial_spec("eval_rotation", "eval_rotation_00", cfg, seed)
    trial = campaign.simulate_trial(spec, cfg, seed, campaign.fixed_mode("rotation"))
    assert trial.metadata["end_reason"] == "" and trial.metadata["n_attempts"] == "1"
    write_trial(tmp_path / "eval_rotation_00.mcap", trial)
    dataset = DatasetConfig.from_dict("sim", SIM_DATASET)
    frames = ingest([tmp_path / "eval_rotation_00.mcap"], tmp_path / "frames.parquet", dataset)
    predictions = frames.select(
        "trial_id", "tick", "t_s", predicted=pl.col("mode").cast(pl.String), truth=pl.col("intent").cast(pl.String)
    ).with_columns(method=pl.lit("4HMMs"))
    write_parquet(predictions, tmp_path / "pred.parquet", {})
    metrics = run_evaluate(
        [tmp_path / "pred.parquet"], [tmp_path / "frames.parquet"], tmp_path / "m.parquet", tmp_path / "l.parquet", tmp_path / "t.parquet"
    )
    row = metrics.row(0, named=True)
    assert row["ended"] == "timed_out"
    assert row["stopped_at_s"] == pytest.approx(frames["t_s"].max() + 0.04)
    assert row["stopped_at_s"] == pytest.approx(cap_s, abs=0.05)
    assert frames["intent"].cast(pl.String)[-1] == "rotation"  # still turning when the cap stopped it
    speeds = measured_speeds(frames.with_columns(pl.col("intent").cast(pl.String)))
    assert speeds["ended"].to_list() == ["timed_out"]
