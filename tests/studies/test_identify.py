"""Identification of the robot from a log: synthetic frames with known values, a simulated trial, the real log."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import polars as pl
import pytest
import yaml

from pipeline.core.config import AXES, DatasetConfig
from pipeline.core.fileio import read_parquet, write_parquet
from pipeline.studies.identify import identify, run
from pipeline.studies.identify_estimators import admittance_velocity, rest_noise, servo_fit, sideways_relation
from pipeline.studies.identify_log import windows_in_log
from pipeline.studies.identify_resim import SIM_DATASET
from pipeline.studies.identify_results import IdentifyConfig
from pipeline.io.ingest import resample

from conftest import KUKA2016, ROOT

TICK = 0.04
STEPS = 4  # control steps (10 ms) per 25 Hz tick


def _frames(t, wrench, x, y, yaw, trial_id="synthetic") -> pl.DataFrame:
    return pl.DataFrame(
        {
            "trial_id": [trial_id] * len(t),
            "tick": np.arange(len(t), dtype=np.int32),
            "t_s": t,
            **{a: wrench[:, i] for i, a in enumerate(AXES)},
            "x": x,
            "y": y,
            "yaw": yaw,
        }
    )


def _pushes(rng, n_ticks, amplitude, hold_ticks=25):
    """Piecewise pushes (a new level every ~1 s, smoothed), shape (n_ticks,)."""
    levels = rng.uniform(-amplitude, amplitude, n_ticks // hold_ticks + 2)
    levels[rng.random(len(levels)) < 0.3] = 0.0
    raw = np.repeat(levels, hold_ticks)[:n_ticks]
    kernel = np.ones(8) / 8
    return np.convolve(raw, kernel, mode="same")


def synthetic_moving(rng, lag_xy, lag_yaw, n_ticks=6000, sign_y=1.0, sign_yaw=1.0, gaps=True) -> pl.DataFrame:
    """Frames of a robot that realises the fraction 1 − exp(−dt/lag) of each admittance step."""
    r = IdentifyConfig().robot
    dt = 1 / r.control_hz
    fx = _pushes(rng, n_ticks, 12.0)
    fy = _pushes(rng, n_ticks, 15.0)
    tz = _pushes(rng, n_ticks, 10.0)
    a_xy, a_yaw = 1 - math.exp(-dt / lag_xy), 1 - math.exp(-dt / lag_yaw)
    vx = a_xy * admittance_velocity(fx, r.m_x, r.b_x, r.dead_zone_n, STEPS, dt)
    vy = a_xy * admittance_velocity(fy, r.m_y, r.b_y, r.dead_zone_n, STEPS, dt)
    wz = a_yaw * admittance_velocity(tz, r.i_z, r.c_z, 0.0, STEPS, dt)
    yaw = np.cumsum(np.r_[0.0, wz[:-1]]) * dt - 2.7
    c, s = np.cos(yaw), np.sin(yaw)
    x = np.cumsum(np.r_[0.0, (c * vx - s * vy)[:-1]]) * dt
    y = np.cumsum(np.r_[0.0, (s * vx + c * vy)[:-1]]) * dt
    every = slice(None, None, STEPS)  # pose measured at each tick's start, force of that tick
    noise = rng.normal(0.0, 0.3, (n_ticks, 6))
    wrench = np.column_stack([fx, sign_y * fy, np.zeros(n_ticks), np.zeros(n_ticks), np.zeros(n_ticks), sign_yaw * tz]) + noise
    frames = _frames(np.arange(n_ticks) * TICK, wrench, x[every] + rng.normal(0, 2e-5, n_ticks), y[every], yaw[every])
    if gaps:  # a logger that missed cycles: the as-of join repeats the last sample
        rows = frames.to_dict(as_series=False)
        for start in rng.choice(n_ticks - 20, 30, replace=False):
            length = int(rng.integers(2, 12))
            for key in (*AXES, "x", "y", "yaw"):
                rows[key][start + 1 : start + 1 + length] = [rows[key][start]] * length
        frames = pl.DataFrame(rows)
    return frames


def synthetic_rest(rng, fast_sd, slow_sd, n_stretches=40, stretch_s=6.0) -> pl.DataFrame:
    """Still stretches, each with its own offset (sd ``slow_sd``) plus white noise (sd ``fast_sd``)."""
    parts = []
    n = int(stretch_s / TICK)
    for k in range(n_stretches):
        wrench = rng.normal(0, 1, 6) * slow_sd + rng.normal(0, 1, (n, 6)) * fast_sd
        parts.append(_frames(np.arange(n) * TICK, wrench, np.full(n, 0.3), np.full(n, 0.1), np.full(n, 1.0), trial_id=f"rest_{k:02d}"))
    return pl.concat(parts)


# ----------------------------------------------------------------------------- synthetic


@pytest.mark.parametrize("lag_xy, lag_yaw", [(0.25, 1.9), (0.12, 0.5)])
def test_servo_fit_recovers_a_known_lag(rng, lag_xy, lag_yaw):
    frames = synthetic_moving(rng, lag_xy, lag_yaw)
    xy, yaw = servo_fit(frames, "xy"), servo_fit(frames, "yaw")
    assert xy.lag_s == pytest.approx(lag_xy, rel=0.2)
    assert yaw.lag_s == pytest.approx(lag_yaw, rel=0.2)
    assert xy.signs == (1, 1) and yaw.signs == (1,)
    assert xy.latency_s == 0.0 and xy.r2 > 0.9


def test_servo_fit_does_not_depend_on_the_sign_convention_of_fy_and_tz(rng):
    """A flange frame turned by π about x negates Fy and Tz: the fit finds the signs, not another lag."""
    state = rng.bit_generator.state
    plain = servo_fit(synthetic_moving(rng, 0.25, 1.9), "xy")
    rng.bit_generator.state = state
    flipped_frames = synthetic_moving(rng, 0.25, 1.9, sign_y=-1.0, sign_yaw=-1.0)
    flipped, flipped_yaw = servo_fit(flipped_frames, "xy"), servo_fit(flipped_frames, "yaw")
    assert flipped.signs == (1, -1) and flipped_yaw.signs == (-1,)
    assert flipped.lag_s == pytest.approx(plain.lag_s, rel=1e-3)  # the noise is not mirrored


def test_sideways_pushes_are_counted_with_their_duration_speed_and_force():
    from pipeline.studies.identify_estimators import _pushes
    from pipeline.studies.identify_log import _trials

    n = 200
    t = np.arange(n) * TICK
    vy = np.zeros(n)
    vy[20:70] = 0.1  # a 2-s push to the left ...
    vy[120:123] = -0.2  # ... a twitch too short to count (0.12 s) ...
    vy[140:165] = -0.15  # ... and a 1-s push back
    wrench = np.zeros((n, 6))
    wrench[:, 0] = 0.01 * (-1.0) ** np.arange(n)  # never the same twice: no tick looks held (a gap)
    wrench[20:70, 1], wrench[140:165, 1] = 8.0, -11.0
    y = np.r_[0.0, np.cumsum(vy[:-1])] * TICK
    cfg = IdentifyConfig()
    pushes = _pushes(_trials(_frames(t, wrench, np.zeros(n), y, np.zeros(n)), cfg), cfg)
    # a central difference is the mean of two steps: each push gains its closing tick (51 and 26)
    assert pushes.n == 2
    assert pushes.median_duration_s == pytest.approx((51 + 26) / 2 * TICK)
    assert pushes.median_peak_speed_m_s == pytest.approx(0.125)
    assert pushes.median_peak_force_n == pytest.approx(9.5)


def test_rest_noise_splits_fast_and_slow_parts(rng):
    fast = np.array([0.8, 0.6, 0.9, 0.1, 0.1, 0.1])
    slow = np.array([2.0, 1.7, 1.9, 0.25, 0.4, 0.65])
    rest = rest_noise(synthetic_rest(rng, fast, slow))
    assert rest.n_stretches == 40
    np.testing.assert_allclose(rest.fast_sd, fast, rtol=0.1)
    np.testing.assert_allclose(rest.slow_sd, slow, rtol=0.3)  # 40 offsets: sd known to ~11 %
    np.testing.assert_allclose(rest.total_sd, np.hypot(fast, slow), rtol=0.3)


def test_rest_noise_needs_still_stretches(rng):
    with pytest.raises(ValueError, match="no still stretch"):
        rest_noise(synthetic_moving(rng, 0.25, 1.9, n_ticks=200, gaps=False).with_columns(pl.col("x") + pl.col("t_s") * 0.1))


def test_missing_columns_are_named():
    with pytest.raises(Exception, match="yaw"):
        identify(pl.DataFrame({"trial_id": ["a"], "tick": [0], "t_s": [0.0]}))


# ----------------------------------------------------------------------------- windows cut from the log


def _window_set(windows: dict[str, tuple[str, np.ndarray]], features=("ty", "tz", "fx")):
    """A SequenceSet of ``windows`` (trial id → (split, array (L, F))), as a Jahmm file would give them."""
    from pipeline.io.sequences import SequenceSet

    names = list(windows)
    frame = pl.DataFrame(
        {
            "seq_id": np.arange(len(names), dtype=np.int64),
            "trial_id": names,
            "condition": ["rottra"] * len(names),
            "intent": ["translation"] * len(names),
            "split": [windows[n][0] for n in names],
        }
    )
    arrays = np.stack([windows[n][1] for n in names])
    return SequenceSet(arrays, frame, tuple(features), arrays.shape[1], "", Path("sequences.parquet"))


def _planted(rng, frames: pl.DataFrame):
    """Windows cut from ``frames`` (trial "synthetic") and printed with six decimals as the Jahmm files are:
    a test window of ticks 1000–1024, a test window of ticks 2000–2023 with one observation the frames never
    show (a log row the 25 Hz resampling dropped), a train window of ticks 500–524; and windows from elsewhere."""
    values = frames.filter(pl.col("trial_id") == "synthetic").sort("tick").select("ty", "tz", "fx").to_numpy()
    dropped = np.concatenate([values[2000:2012], rng.normal(0, 5, (1, 3)), values[2012:2024]])
    windows = {"test_a": ("test", values[1000:1025]), "test_b": ("test", dropped), "train_a": ("train", values[500:525])}
    windows |= {f"other_{k}": ("test" if k % 2 else "train", rng.normal(0, 5, (25, 3))) for k in range(6)}
    return _window_set({name: (split, np.round(w, 6)) for name, (split, w) in windows.items()})


def test_windows_cut_from_the_log_are_found_and_exactly_their_ticks_left_out(rng):
    frames = synthetic_moving(rng, 0.25, 1.9, n_ticks=3000, gaps=False)
    found = windows_in_log(frames, _planted(rng, frames))
    assert found.n_windows == {"test": 5, "train": 4}
    assert (found.count("test"), found.count("train")) == (2, 1)
    spans = {w.window: (w.first_tick, w.last_tick, w.n_observations) for w in found.found}
    assert spans == {"test_a": (1000, 1024, 25), "test_b": (2000, 2023, 24), "train_a": (500, 524, 25)}
    ((trial, ticks),) = found.ticks("test").items()
    assert trial == "synthetic" and ticks.tolist() == [*range(1000, 1025), *range(2000, 2024)]
    assert found.ticks("train")["synthetic"].tolist() == list(range(500, 525))  # found, but the train split may serve
    # the six decimals need the tolerance; nothing weaker than a match finds a window
    assert windows_in_log(frames, _planted(rng, frames), tolerance=1e-9).found == ()


def test_windows_of_features_the_frames_lack_are_refused_naming_the_file(rng):
    frames = synthetic_moving(rng, 0.25, 1.9, n_ticks=100, gaps=False)
    with pytest.raises(Exception, match=r"sequences.parquet: metadata.features: .*'speed'"):
        windows_in_log(frames, _window_set({"w": ("test", np.zeros((25, 3)))}, features=("ty", "tz", "speed")))


def test_left_out_ticks_move_no_estimator_and_cut_the_stretches(rng):
    """Whatever the left-out rows hold, identify gives the same; without leaving them out it does not."""
    moving = synthetic_moving(rng, 0.25, 1.9, n_ticks=3000)
    frames = pl.concat([moving, synthetic_rest(rng, np.full(6, 0.3), np.full(6, 1.0), n_stretches=6)], how="diagonal_relaxed")
    leave_out = windows_in_log(frames, _planted(rng, frames)).ticks("test")
    leave_out["rest_02"] = np.arange(70, 80)  # a still stretch of 150 ticks: cut into 70 and 70
    left = pl.DataFrame(
        [(trial, int(tick)) for trial, ticks in leave_out.items() for tick in ticks],
        schema={"trial_id": pl.String, "tick": pl.Int32},
        orient="row",
    ).with_columns(left=pl.lit(True))
    marked = frames.join(left, on=["trial_id", "tick"], how="left", maintain_order="left")
    garbage = marked.with_columns(
        *[
            pl.when(pl.col("left")).then(pl.lit(float(v))).otherwise(pl.col(c)).alias(c)
            for c, v in zip((*AXES, "x", "y", "yaw"), rng.normal(0, 50, len(AXES) + 3))
        ]
    ).drop("left")
    changed = frames.join(garbage, on=["trial_id", "tick"]).filter(pl.col("fx") != pl.col("fx_right")).height
    assert changed == sum(len(t) for t in leave_out.values())  # exactly the left-out rows hold garbage
    clean, dirty = identify(frames, leave_out=leave_out), identify(garbage, leave_out=leave_out)
    assert clean.to_dict() == dirty.to_dict()
    assert identify(garbage).to_dict() != clean.to_dict()
    assert rest_noise(frames, leave_out=leave_out).n_stretches == rest_noise(frames).n_stretches + 1
    # the servo fit sees fewer ticks: the left-out ones and the settling after each cut
    assert servo_fit(frames, "xy", leave_out=leave_out).n_ticks < servo_fit(frames, "xy").n_ticks - 2 * 49


# ----------------------------------------------------------------------------- simulated trial


def _sim_frames(sim_cfg, campaign, trial_id, seed):
    from pipeline.sim.campaign import simulate_trial, trial_spec

    spec = trial_spec(campaign, trial_id, sim_cfg, seed)
    spec = dataclasses.replace(spec, attempts=spec.attempts[:2])
    return resample(simulate_trial(spec, sim_cfg, seed), DatasetConfig.from_dict("sim", SIM_DATASET))


def test_fit_recovers_the_simulators_lag_from_an_ingested_trial(seed):
    from pipeline.sim.config import sim_config_from_dict

    sim_cfg = sim_config_from_dict({"servo": {"lag_s": 0.2, "lag_yaw_s": 1.0}})
    sideways = _sim_frames(sim_cfg, "train_impedance", "train_impedance_01", seed)
    rotation = _sim_frames(sim_cfg, "train_rotation", "train_rotation_00", seed)
    assert servo_fit(sideways, "xy").lag_s == pytest.approx(0.2, rel=0.2)
    assert servo_fit(rotation, "yaw").lag_s == pytest.approx(1.0, rel=0.2)
    relation = sideways_relation(sideways)
    assert relation.at_reference is not None and relation.slope > 0


def test_fit_recovers_the_simulators_dead_time_and_the_replay_carries_it(seed):
    from pipeline.studies.identify_estimators import _servo_fit
    from pipeline.studies.identify_log import _trials
    from pipeline.studies.identify_resim import replay_forces
    from pipeline.studies.identify_results import IdentifyConfig
    from pipeline.sim.config import sim_config_from_dict

    delayed = sim_config_from_dict({"servo": {"lag_s": 0.2, "lag_yaw_s": 0.5, "dead_time_s": 0.12}})
    frames = _sim_frames(delayed, "train_impedance", "train_impedance_01", seed)
    fit = servo_fit(frames, "xy")
    assert fit.latency_s == pytest.approx(0.12) and fit.r2 > fit.r2_zero_latency
    assert fit.lag_s == pytest.approx(0.2, rel=0.2)
    cfg = IdentifyConfig()
    (original,) = _trials(frames, cfg)
    for sim_cfg, latency in ((delayed, 0.12), (sim_config_from_dict({"servo": {"lag_s": 0.2, "lag_yaw_s": 0.5}}), 0.0)):
        (replayed,) = replay_forces([original], sim_cfg)
        assert _servo_fit([replayed], "xy", cfg).latency_s == pytest.approx(latency)


def test_replaying_a_trials_own_forces_reproduces_its_motion(seed):
    """The replay drives the simulated robot with recorded forces: fed a simulated trial's own
    (25 Hz) forces, the robot moves as it did in that trial, and the fit recovers the lag."""
    from pipeline.studies.identify_estimators import _servo_fit
    from pipeline.studies.identify_log import _trials
    from pipeline.studies.identify_resim import replay_forces
    from pipeline.studies.identify_results import IdentifyConfig
    from pipeline.sim.config import sim_config_from_dict

    sim_cfg = sim_config_from_dict({"servo": {"lag_s": 0.2, "lag_yaw_s": 0.5}})
    frames = _sim_frames(sim_cfg, "train_impedance", "train_impedance_01", seed)
    cfg = IdentifyConfig()
    (original,) = _trials(frames, cfg)
    (replayed,) = replay_forces([original], sim_cfg)
    ok = np.isfinite(original.v_lat) & np.isfinite(replayed.v_lat)
    assert ok.sum() > 100 and np.abs(original.v_lat[ok]).max() > 0.05
    # the same motion up to the 25 Hz hold of the forces (the trial itself used 100 Hz samples)
    err = np.abs(replayed.v_lat[ok] - original.v_lat[ok])
    assert np.sqrt(np.mean(err**2)) < 0.05 * np.abs(original.v_lat[ok]).max()  # a 0.3 s lag gives 0.095
    assert np.corrcoef(replayed.yaw_rate[ok], original.yaw_rate[ok])[0, 1] > 0.95
    assert replayed.gap.tolist() == original.gap.tolist()  # the log's own ticks and gaps
    assert _servo_fit([replayed], "xy", cfg).lag_s == pytest.approx(0.2, rel=0.1)


def test_run_writes_json_with_the_source_hash_and_a_table(tmp_path, seed, rng):
    from pipeline.sim.config import SimConfig

    # still stretches from synthetic rest: whether the simulated person rests still is not the point here
    frames = pl.concat(
        [_sim_frames(SimConfig(), "train_impedance", trial_id, seed) for trial_id in ("train_impedance_00", "train_impedance_01")]
        + [synthetic_rest(rng, np.full(6, 0.3), np.full(6, 1.0), n_stretches=4)],
        how="diagonal_relaxed",
    )
    path = tmp_path / "frames.parquet"
    write_parquet(frames, path, {"contract": "frames", "dataset": "sim", "sources": {"t.mcap": "ab" * 32}})
    stem = tmp_path / "tables" / "table_robot_identification"
    document = run(path, tmp_path / "robot_identification.json", stem, sim_check=False)
    written = json.loads((tmp_path / "robot_identification.json").read_text())
    assert written == document
    assert written["sources"] == {"t.mcap": "ab" * 32}
    assert set(written["proposed_sim_config"]) == {"servo", "sensor", "board"}
    sensor = written["proposed_sim_config"]["sensor"]
    vibration = {"vibration_sd", "vibration_speed_scale_m_s", "vibration_from_fx", "vibration_from_fy"}
    assert set(sensor) == {"white_sd", "smooth_sd", "smooth_tau_s", "drift_sd", "drift_tau_s", "residual"} | vibration
    assert len(sensor["vibration_sd"]) == 2 and all(len(sensor[k]) == 6 for k in ("vibration_from_fx", "vibration_from_fy"))
    assert all(len(sensor[key]) == 6 for key in ("white_sd", "smooth_sd", "smooth_tau_s", "drift_sd"))
    assert written["proposed_sim_config"]["board"]["grip_offset_m"] > 0
    for ext in (".md", ".tex", ".csv"):
        assert (stem.parent / (stem.name + ext)).exists()
    assert "within 25 %" in (stem.parent / (stem.name + ".md")).read_text()


def test_run_refuses_frames_without_sources(tmp_path, rng):
    path = tmp_path / "frames.parquet"
    write_parquet(synthetic_rest(rng, np.ones(6), np.ones(6), n_stretches=2), path, {"contract": "frames"})
    with pytest.raises(Exception, match="sources"):
        run(path, tmp_path / "out.json", None, sim_check=False)
    assert not (tmp_path / "out.json").exists()


# ----------------------------------------------------------------------------- the real log


@pytest.fixture(scope="module")
def real_frames_path(tmp_path_factory):
    if not KUKA2016.is_dir():
        pytest.skip(f"real 2016 recordings not found at {KUKA2016} (a clone without ../shared)")
    from pipeline.io import ingest
    from pipeline.io.kuka2016 import run_datarecord

    section = yaml.safe_load((ROOT / "workflow" / "config.yaml").read_text())["datasets"]["kuka2016"]
    cfg = DatasetConfig.from_dict("kuka2016", section)
    folder = tmp_path_factory.mktemp("kuka2016")
    run_datarecord(KUKA2016 / section["datarecord"], folder / "datarecord.mcap", cfg)
    ingest.run([folder / "datarecord.mcap"], folder / "frames.parquet", cfg)
    return folder / "frames.parquet"


@pytest.fixture(scope="module")
def real_sequences_path(real_frames_path):
    """The kuka2016 Jahmm windows with the workflow's seeded 2:1 split (beside the frames)."""
    from pipeline.core.config import SegmentConfig
    from pipeline.io.kuka2016 import run_jahmm

    config = yaml.safe_load((ROOT / "workflow" / "config.yaml").read_text())
    section = {**config["datasets"]["kuka2016"], "path": str(KUKA2016)}
    path = real_frames_path.parent / "sequences.parquet"
    run_jahmm(DatasetConfig.from_dict("kuka2016", section), SegmentConfig.from_dict(config["segment"], config["seed"]), path)
    return path


def test_the_real_test_splits_windows_are_found_in_the_log(real_frames_path, real_sequences_path):
    """60 of the 120 translation windows were cut from DataRecord.txt (none of the rotation ones): 17 of them lie in
    the test split. The six printed decimals need a tolerance; any from 5e-7 to 1e-3 finds the same windows."""
    from pipeline.io.sequences import read_sequences

    frames, _ = read_parquet(real_frames_path)
    windows = read_sequences(real_sequences_path)
    found = windows_in_log(frames, windows)
    assert (found.count("test"), found.count("train")) == (17, 43)
    assert {w.intent for w in found.found} == {"translation"}
    assert min(w.n_observations for w in found.found) >= 16  # the rest fell between two 25 Hz ticks
    first = {w.window: (w.first_tick, w.last_tick) for w in found.found}
    assert first["dataTrainTra_001"][1] - first["dataTrainTra_001"][0] == 24
    for tolerance in (5e-7, 1e-3):
        assert windows_in_log(frames, windows, tolerance=tolerance).found == found.found
    assert 250 <= sum(len(t) for t in found.ticks("test").values()) <= 320


def test_real_log_identification_is_plausible(real_frames_path):
    frames, _ = read_parquet(real_frames_path)
    ident = identify(frames)
    assert 3.0 <= ident.sideways.at_reference <= 9.0  # the log shows about 5–6 N at 0.1 m/s
    for axis in (0, 1):
        assert 1.0 <= ident.rest.total_sd[axis] <= 4.0  # the log shows about 2 N
    assert 0.1 <= ident.servo_xy.lag_s <= 0.5 and ident.servo_xy.r2 > 0.7
    # the real rest noise is smooth, not white: high lag-1 autocorrelation at 25 Hz
    assert min(ident.rest.lag1[i] for i in (0, 1, 3, 4, 5)) > 0.85
    model = ident.rest.model
    assert all(w < s for w, s in zip(model.white_sd, model.smooth_sd))
    assert model.residual_by_drift_tau["10"] > 2 * model.residual_by_drift_tau[f"{model.drift_tau_s:g}"]
    # the board's axis a few cm below the sensor; both torques say so, in the contract frame's signs
    assert 0.04 <= ident.grip.from_tx_m <= 0.1 and 0.04 <= ident.grip.from_ty_m <= 0.1
    assert ident.servo_yaw.lag_s > ident.servo_xy.lag_s  # the real rotation was heavier still
    # the hand carried about half the 2 kg board at rest (the person model's weight_share is drawn around it)
    carried = abs(ident.rest.unheld_fz_n - ident.rest.held_fz_n) / (2.0 * 9.81)
    from pipeline.sim.config import SimConfig

    low, high = SimConfig().person.weight_share
    assert 0.4 <= carried <= 0.6 and low <= carried <= high
    # impedance explains the motion better than either prediction column driving the mode
    assert max(ident.servo_xy.mode_hypotheses.values()) == ident.servo_xy.mode_hypotheses["impedance"]


def test_real_log_run_with_sim_check(real_frames_path, real_sequences_path, tmp_path):
    document = run(
        real_frames_path, tmp_path / "robot_identification.json", tmp_path / "table", sim_check=True, real_sequences=real_sequences_path
    )
    assert document["log_sha256"] and len(document["log_sha256"]) == 64
    left = document["left_out"]  # the log's ticks in the real test split's windows
    assert left["windows_found"] == {"test": 17, "train": 43} and left["windows_searched"] == {"test": 80, "train": 160}
    assert 250 <= left["ticks_left_out"] <= 320 and left["pieces"] > 1
    assert f"the {left['ticks_left_out']} ticks of the log" in (tmp_path / "table.md").read_text()
    rows = {row["quantity"]: row for row in document["comparison"]}
    for name in (
        "rest sd Fx",
        "rest sd Fy",
        "rest sd Tz",
        "rest tick-to-tick change sd Fx",
        "rest tick-to-tick change sd Ty",
        "rest tick-to-tick change sd Tz",
        "rest lag-1 autocorrelation Fx (25 Hz)",
        "rest lag-1 autocorrelation Ty (25 Hz)",
        "grip offset below the sensor (Tx on Fy)",
        "robot, the log's forces: yaw rate per Tz (fit: fraction/c)",
        "robot, the log's forces: x/y speed per force beyond dead zone (fit: fraction/b)",
    ):
        assert rows[name]["within_25_percent"], rows[name]
    # the identified command structure, dead time included, reproduces the log's sideways relation
    delayed = [row for name, row in rows.items() if name.startswith("robot with the identified 0.12 s dead time")]
    assert len(delayed) == 2 and all(row["within_25_percent"] for row in delayed), delayed


def test_real_log_is_rough_while_moving_and_the_sensor_config_says_so(real_frames_path):
    """The real estimate vibrates with the flange's speed, not its yaw rate; the simulator's values are the fit."""
    from pipeline.studies.identify_estimators import motion_vibration
    from pipeline.sim.config import SensorConfig
    from pipeline.sim.sensor import vibration_sd_from_excess

    frames, _ = read_parquet(real_frames_path)
    found = motion_vibration(frames)
    assert found.moving_sd[0] > 4 * found.still_sd[0] and found.moving_sd[1] > 4 * found.still_sd[1]
    assert all(fx < 0 for fx, _ in found.yaw_excess)  # a yaw term adds nothing on Fx
    cfg = SensorConfig()
    assert found.speed_scale_m_s == pytest.approx(cfg.vibration_speed_scale_m_s, rel=0.05)
    for i in (0, 1):
        assert vibration_sd_from_excess(cfg, found.excess[i]) == pytest.approx(cfg.vibration_sd[i], rel=0.02)
    assert found.from_fx[4] == pytest.approx(cfg.vibration_from_fx[4], abs=0.005)
    assert found.from_fy[5] == pytest.approx(cfg.vibration_from_fy[5], abs=0.005)


def test_a_piece_of_log_shorter_than_the_fit_margin_keeps_its_length():
    # Leaving the test-split windows out cuts the log into pieces; one may be shorter than the margin
    # the fit widens its moving ticks by (seed 7's split left a 10-tick piece against a 27-tick widening).
    from pipeline.studies.identify_log import _dilate

    short = np.zeros(10, dtype=bool)
    short[3] = True
    assert _dilate(short, 13).tolist() == [True] * 10
    long = np.zeros(40, dtype=bool)
    long[20] = True
    assert np.flatnonzero(_dilate(long, 2)).tolist() == [18, 19, 20, 21, 22]
