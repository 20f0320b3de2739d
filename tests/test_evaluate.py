"""A small closed-loop run end to end: recognizer in the simulator's loop → MCAP → ingest → replay → metrics."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from pipeline.config import DatasetConfig
from pipeline.evaluate import (
    RecognizerConfig,
    fit_switchfunc,
    load_recognizer,
    measured_speeds,
    read_switchfunc,
    run_closed_loop,
    run_evaluate,
    run_replay,
    write_switchfunc,
)
from pipeline.ingest import run as ingest
from pipeline.model_file import HmmModel, HmmParams, TrainingRecord, json_sha256, write_model
from pipeline.recognizers import SwitchFuncParams
from pipeline.sim.config import sim_config_from_dict

SIM_DATASET = {"calibration": {"offsets": {"fx": -3.6, "fy": 3.0, "fz": -14.5}, "ty_correction": "running2hmms"}}


def _model(rng, intent, mean):
    n = 2
    params = HmmParams(np.full(n, 0.5), np.full((n, n), 0.5), np.array(mean, float) + rng.normal(scale=0.1, size=(n, 3)),
                       np.tile(np.eye(3) * 4.0, (n, 1, 1)))
    record = TrainingRecord("0" * 64, 1, 0.0, 0, 1, True, {}, json_sha256({}))
    return HmmModel(params, ("ty", "tz", "fx"), 25, intent, ("rotation", "translation"), "2HMMs_RotTra", record)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["2HMMs_RotTra", "SwitchFunc"])
def test_closed_loop_trial_end_to_end(tmp_path, rng, seed, method):
    models = tmp_path / "models" / "2HMMs_RotTra"
    # Hand-made models: rotation expects torque about z, translation a pull along x.
    write_model(_model(rng, "rotation", [0.0, 2.0, 0.0]), models / "rotation.json")
    write_model(_model(rng, "translation", [0.0, 0.0, -3.0]), models / "translation.json")
    write_switchfunc(SwitchFuncParams(f0=4.0, delta=3.0, mu=5.5, sigma=3.0), tmp_path / "sf.json", "test")
    switchfunc = read_switchfunc(tmp_path / "sf.json")
    dataset = DatasetConfig.from_dict("sim", SIM_DATASET)
    rec_cfg = RecognizerConfig()
    cfg = sim_config_from_dict({})
    out = tmp_path / "raw" / method
    paths = run_closed_loop("eval_combined", method, out, cfg, seed, dataset, tmp_path / "models", rec_cfg, switchfunc,
                            trial_ids=["eval_combined_00"])
    assert [p.name for p in paths] == ["eval_combined_00.mcap"]
    frames = ingest(paths, tmp_path / "frames.parquet", dataset)
    assert (frames["predicted_" + method].is_not_null()).all()
    predictions = run_replay([tmp_path / "frames.parquet"], tmp_path / "pred.parquet",
                             [load_recognizer(method, models if method != "SwitchFunc" else None, rec_cfg, switchfunc)])
    # The recognizer in the loop (streaming, on raw samples calibrated by the hook) and the
    # offline replay (batch, on the ingested frames) must decide the same at every tick.
    assert predictions["recorded"].null_count() == 0
    assert (predictions["predicted"] == predictions["recorded"]).all()
    assert (predictions["predicted"] == frames["mode"].cast(pl.String)).all()
    # (With these crude models the person may give up before the rotation part: that is physics.)
    assert "translation" in set(predictions["truth"])
    metrics = run_evaluate([tmp_path / "pred.parquet"], [tmp_path / "frames.parquet"], tmp_path / "m.parquet",
                           tmp_path / "l.parquet", tmp_path / "t.parquet")
    row = metrics.row(0, named=True)
    # a run lasts at least until the person gives up: patience is 2.5 s or more without progress
    assert row["task"] == "COMBINED" and row["method"] == method and 0 <= row["accuracy"] <= 1 and row["run_time_s"] > 2
    latencies = pl.read_parquet(tmp_path / "l.parquet")
    assert latencies["intent"][0] == "translation" and latencies.height == len(set(latencies["intent"]))


def test_switchfunc_fit_uses_labelled_ticks_only():
    frames = pl.DataFrame({"intent": ["rest", "rotation", "translation", "rest"], "fx": [100.0, 3.0, 0.0, 100.0],
                           "fy": [0.0, 4.0, 10.0, 0.0]})
    p = fit_switchfunc(frames)
    assert p.mu == pytest.approx(7.5) and p.sigma == pytest.approx(np.std([5.0, 10.0], ddof=1))


def test_measured_speeds_per_task():
    t = np.arange(10) * 0.04
    frames = pl.DataFrame({
        "trial_id": ["r"] * 10 + ["t"] * 10, "tick": list(range(10)) * 2, "t_s": list(t) * 2,
        "intent": ["rotation"] * 10 + ["translation"] * 10, "task": ["ROTATION"] * 10 + ["TRANSLATION"] * 10,
        "speed": ["fast"] * 10 + ["slow"] * 10,
        "yaw": list(np.linspace(0, 0.36, 10)) + [0.0] * 10, "x": [0.0] * 10 + list(np.linspace(0, 0.04, 10)),
        "y": [0.0] * 20})
    speeds = measured_speeds(frames).sort("trial_id")
    assert speeds["speed"].to_list() == pytest.approx([0.36 / 0.4, 0.04 / 0.4])
    assert speeds["setting"].to_list() == ["fast", "slow"]
