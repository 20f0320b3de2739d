"""Causal 25 Hz resampling, calibration and the checks the ingest applies."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from conftest import make_trial
from pipeline.core.config import Calibration, DatasetConfig
from pipeline.core.errors import TrialFormatError
from pipeline.io.ingest import calibrate, resample, run
from pipeline.io.mcap_writer import write_trial

MS = 1_000_000


def _cfg(**overrides) -> DatasetConfig:
    return DatasetConfig.from_dict("test", overrides)


def test_grid_takes_latest_sample_at_or_before_each_tick(rng):
    # Irregular sample times, including one exactly on a tick and long-ish gaps.
    t = np.array([0, 7, 33, 40, 41, 79, 80, 119, 150, 161, 199, 233]) * MS + 5 * MS
    fx = np.arange(len(t), dtype=float) * 10.0
    frames = resample(make_trial(t, force=np.column_stack([fx, -fx, fx * 0])), _cfg())
    # Ticks at 5 + 40k ms from the first sample to the last (233 + 5 ms): k = 0..5.
    assert frames["tick"].to_list() == [0, 1, 2, 3, 4, 5]
    assert frames["t_s"].to_list() == pytest.approx([0, 0.04, 0.08, 0.12, 0.16, 0.20])
    # Expected as-of indices by hand: tick 0 → sample 0 (t=0); 40 → sample 3 (t=40 exactly);
    # 80 → sample 6; 120 → sample 7 (t=119); 160 → sample 8 (t=150, not 161); 200 → sample 10 (199).
    assert frames["fx"].to_list() == [0, 30, 60, 70, 80, 100]
    assert frames["fy"].to_list() == [0, -30, -60, -70, -80, -100]


def test_no_future_sample_leaks_into_a_tick(rng):
    """Every tick's value must come from a sample at or before it: checked against all samples."""
    t = np.sort(rng.choice(np.arange(0, 5000), size=800, replace=False)) * MS
    values = rng.normal(size=(len(t), 3))
    frames = resample(make_trial(t, force=values), _cfg())
    tick_ns = t[0] + np.arange(frames.height) * 40 * MS
    source = np.searchsorted(t, tick_ns, side="right") - 1
    assert (t[source] <= tick_ns).all()
    np.testing.assert_array_equal(frames["fx"].to_numpy(), values[source, 0])
    # The value of the first sample after each tick differs (random data), so a leak would show.
    later = np.minimum(source + 1, len(t) - 1)
    assert (frames["fx"].to_numpy() != values[later, 0]).sum() > 0.9 * frames.height


def test_labels_are_held_between_changes_and_metadata_becomes_columns():
    t = np.arange(0, 1000, 10) * MS
    trial = make_trial(
        t,
        intents=(("rest", 0), ("rotation", 95 * MS), ("rest", 600 * MS)),
        modes=(("impedance", 0), ("rotation", 200 * MS)),
        metadata={"end_reason": "path_done"},
    )
    frames = resample(trial, _cfg())
    intent = frames["intent"].cast(pl.String).to_list()
    assert intent[:3] == ["rest", "rest", "rest"] and intent[3] == "rotation"  # tick at 120 ms
    assert intent[14] == "rotation" and intent[15] == "rest"  # 560 ms vs 600 ms
    assert frames["mode"].cast(pl.String).to_list()[4:6] == ["impedance", "rotation"]
    assert set(frames["task"].to_list()) == {"ROTATION"} and set(frames["meta_end_reason"]) == {"path_done"}


def test_calibration_offsets_and_2016_ty_correction():
    cal = Calibration.from_dict({"offsets": {"fx": -3.6, "fy": 3.0, "fz": -14.5}, "ty_correction": "running2hmms"}, "c")
    raw = np.tile([3.6, -3.0, 14.5, 0.0, 1.0, 0.5], (4, 1))
    j7 = np.array([0.5, -0.5, -1.5, 0.0])
    out = calibrate(raw, cal, j7)
    np.testing.assert_allclose(out[:, :4], 0.0, atol=1e-12)
    np.testing.assert_allclose(out[:, 4], [1 - 0.4, 1 + 0.15, 1 + (-0.45 + 0.6), 1.0])
    np.testing.assert_allclose(out[:, 5], 0.5)
    four = Calibration.from_dict({"ty_correction": "running4hmms"}, "c")
    np.testing.assert_allclose(calibrate(raw, four, j7)[:, 4], [1 - 0.4, 1 + 0.4 + 0.15, 1 + (-0.45 + 0.6), 1.0])


@pytest.mark.parametrize(
    "case, match",
    [
        ("nan", r"force.x: expected finite values, got nan at message 3"),
        ("inf", r"torque.z: expected finite values, got inf"),
        ("backwards", r"time goes backwards at message 3"),
        ("gap", r"gap of 240.0 ms after message 2 exceeds max_gap_ms=200"),
        ("label", r"/intent/truth: expected one of \['rotation', 'translation', 'rest'\], got 'spin'"),
    ],
)
def test_bad_streams_are_refused(case, match):
    t = np.arange(10) * 10 * MS
    force, torque = np.zeros((10, 3)), np.zeros((10, 3))
    intents = (("rest", 0),)
    if case == "nan":
        force[3, 0] = np.nan
    elif case == "inf":
        torque[5, 2] = np.inf
    elif case == "backwards":
        t[3] = t[2] - 1
    elif case == "gap":
        t[3:] += 230 * MS
    elif case == "label":
        intents = (("spin", 0),)
    with pytest.raises(TrialFormatError, match=match):
        resample(make_trial(t, force, torque, intents=intents), _cfg(), "bad.mcap")


def test_run_writes_zstd_parquet_with_units_and_source_hashes(tmp_path):
    t = np.arange(0, 2000, 10) * MS
    paths = []
    for i in range(2):
        paths.append(tmp_path / f"trial{i}.mcap")
        write_trial(paths[-1], make_trial(t, trial_id=f"trial{i}"))
    out = tmp_path / "frames.parquet"
    frames = run(paths, out, _cfg())
    assert frames.height == 2 * 50
    import pyarrow.parquet as pq

    meta = pq.read_metadata(out)
    assert meta.row_group(0).column(0).compression == "ZSTD"
    kv = {k.decode(): v.decode() for k, v in meta.metadata.items()}
    assert json.loads(kv["units"])["tz"] == "N·m"
    assert set(json.loads(kv["sources"])) == {"trial0.mcap", "trial1.mcap"}
    first = out.read_bytes()
    run(paths, out, _cfg())
    assert out.read_bytes() == first, "rerun must give byte-identical Parquet"


def test_other_flange_frames_are_turned_into_the_contract_frame():
    t = np.arange(0, 200, 10) * MS
    raw = np.tile([1.0, 2.0, 3.0], (len(t), 1))
    trial = make_trial(t, force=raw, torque=raw)
    down = resample(trial, _cfg(frame="x_person_z_down", calibration={"offsets": {"fy": -1.0}}))
    # Offsets act in the recorded frame first (fy 2 - 1 = 1), then y and z change sign.
    assert down.select("fx", "fy", "fz", "tx", "ty", "tz").row(0) == (1.0, -1.0, -3.0, 1.0, -2.0, -3.0)
    back = resample(trial, _cfg(frame="x_base_z_down"))
    assert back.select("fx", "fy", "fz", "tx", "ty", "tz").row(0) == (-1.0, 2.0, -3.0, -1.0, 2.0, -3.0)
    # The flange x axis turns round: yaw gains π (wrapped to (-π, π]).
    assert back["yaw"][0] == pytest.approx(np.pi) and down["yaw"][0] == pytest.approx(0.0)


def test_dataset_config_refuses_unknown_keys():
    from pipeline.core.errors import ConfigError

    with pytest.raises(ConfigError, match=r"datasets.test.max_gap: unknown key"):
        DatasetConfig.from_dict("test", {"max_gap": 200})


def test_two_files_of_one_trial_are_refused(tmp_path):
    t = np.arange(0, 500, 10) * MS
    for name in ("a.mcap", "b.mcap"):
        write_trial(tmp_path / name, make_trial(t, trial_id="same"))
    with pytest.raises(TrialFormatError, match="b.mcap: metadata trial_id: expected a unique trial id"):
        run([tmp_path / "a.mcap", tmp_path / "b.mcap"], tmp_path / "frames.parquet", _cfg())
    assert not (tmp_path / "frames.parquet").exists()


def test_asof_equals_polars_join_asof(rng):
    """The searchsorted as-of must give what polars' join_asof gives: ties, nulls, labels, unsorted samples."""
    from pipeline.io.ingest import _asof

    def polars_asof(grid, samples, columns):
        right = pl.DataFrame({"t_ns": samples, **columns})
        return pl.DataFrame({"t_ns": grid}).join_asof(right, on="t_ns", strategy="backward").drop("t_ns")

    grid = 40 * MS * np.arange(200, dtype=np.int64)
    for case in ("increasing", "ties", "late_start", "exact", "one"):
        n = 1 if case == "one" else 500
        t = np.sort(rng.integers(0, 8000 * MS, size=n)).astype(np.int64)
        if case == "ties":
            t[10:20] = t[10]
            t[100:103] = grid[5]
            t = np.sort(t)
        if case == "exact":
            t = grid.copy()
            n = len(t)
        if case != "late_start":
            t[0] = 0
        columns = {"v": rng.normal(size=n), "label": [f"l{i}" for i in range(n)]}
        ours, reference = _asof(grid, t, columns), polars_asof(grid, t, columns)
        assert ours.schema == reference.schema and ours.equals(reference, null_equal=True), case
    t = np.array([0, 50, 20], dtype=np.int64) * MS
    with pytest.raises(pl.exceptions.InvalidOperationError):
        _asof(grid, t, {"v": np.zeros(3)})


def _per_message_read_records(path):
    """The reader before the bulk path: mcap's ``iter_messages``, one message at a time."""
    import io

    from mcap.reader import make_reader

    from pipeline.io import mcap_messages

    groups = {}
    with open(path, "rb") as f:
        reader = make_reader(io.BytesIO(f.read()), validate_crcs=True)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            entry = groups.setdefault(channel.topic, (schema.name, [], []))
            entry[1].append(message.log_time)
            entry[2].append(message.data)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return {t: mcap_messages.RawTopic.from_payloads(m, ts, p) for t, (m, ts, p) in groups.items()}, metadata


def _per_message_joints(source, topic, raw):
    from mcap_ros2.decoder import DecoderFactory

    from pipeline.io import mcap_messages
    from pipeline.core.trial import JointSeries

    decoder = DecoderFactory().decoder_for("cdr", mcap_messages._schema_stub(raw.msg_type))
    decoded = [decoder(p) for p in raw.payloads]
    names = tuple(decoded[0].name)
    return JointSeries(raw.t_ns, names, np.array([list(d.position) for d in decoded]).reshape(len(decoded), len(names)))


def _per_message_stamped(blocks, n, width, source, topic):
    """WrenchStamped (6 floats) / PoseStamped (7) payloads decoded one by one by mcap-ros2's decoder."""
    from mcap_ros2.decoder import DecoderFactory

    from pipeline.io import mcap_messages

    msg_type = {6: "geometry_msgs/msg/WrenchStamped", 7: "geometry_msgs/msg/PoseStamped"}[width]
    decoder = DecoderFactory().decoder_for("cdr", mcap_messages._schema_stub(msg_type))
    out = np.empty((n, width))
    for rows, data in blocks.values():
        for row, payload in zip(rows.tolist(), data):
            m = decoder(payload.tobytes())
            if width == 6:
                parts = (m.wrench.force, m.wrench.torque)
                out[row] = [getattr(v, a) for v in parts for a in "xyz"]
            else:
                p, q = m.pose.position, m.pose.orientation
                out[row] = [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
    return out


def _polars_asof(grid_ns, sample_ns, columns):
    right = pl.DataFrame({"t_ns": sample_ns, **columns})
    return pl.DataFrame({"t_ns": grid_ns}).join_asof(right, on="t_ns", strategy="backward").drop("t_ns")


def test_frames_parquet_is_byte_identical_to_the_per_message_path(tmp_path, rng, monkeypatch):
    """Bulk MCAP reading, bulk CDR decoding and the searchsorted as-of against per-message reading, mcap-ros2's
    decoder and polars' join_asof: the same Parquet bytes."""
    from mcap.writer import CompressionType

    from pipeline.io import ingest, mcap_trial
    from pipeline.core.trial import JointSeries, LabelSeries, PoseSeries

    paths = []
    for k, compression in enumerate([CompressionType.ZSTD, CompressionType.NONE, CompressionType.LZ4]):
        n = 4000 + 1000 * k
        t = np.cumsum(rng.integers(5 * MS, 15 * MS, size=n)).astype(np.int64)
        trial = make_trial(
            t,
            rng.normal(size=(n, 3)),
            rng.normal(size=(n, 3)),
            trial_id=f"t{k}",
            intents=(("rest", 0), ("rotation", int(t[n // 4])), ("rest", int(t[n // 2]))),
            modes=(("impedance", int(t[0])), ("rotation", int(t[n // 3]))),
            metadata={"end_reason": "path_done"},
            predicted={"hmm2": LabelSeries(t[[3, 50, 51]], ("rotation", "translation", "rotation"))},
        )
        aux = slice(None, None, 4)
        trial = type(trial)(
            **{
                **trial.__dict__,
                "pose": PoseSeries.planar(t[5::2], *rng.normal(size=(3, len(t[5::2])))),  # starts late
                "joints": JointSeries(t[aux], ("J1", "J7"), rng.normal(size=(len(t[aux]), 2))),
            }
        )
        paths.append(tmp_path / f"t{k}.mcap")
        write_trial(paths[-1], trial, compression=compression)
    cfg = _cfg(calibration={"offsets": {"fx": -3.6}, "ty_correction": "running2hmms", "joint7_name": "J7"})
    run(paths, tmp_path / "bulk.parquet", cfg)
    monkeypatch.setattr(mcap_trial, "_read_records", _per_message_read_records)
    monkeypatch.setattr(mcap_trial, "_decode_joint_states", _per_message_joints)
    monkeypatch.setattr(mcap_trial, "_decode_stamped_blocks", _per_message_stamped)
    monkeypatch.setattr(ingest, "_asof", _polars_asof)
    run(paths, tmp_path / "per_message.parquet", cfg)
    assert (tmp_path / "bulk.parquet").read_bytes() == (tmp_path / "per_message.parquet").read_bytes()


# ----------------------------------------------------------------------------- nothing silent


@pytest.mark.parametrize(
    "metadata, match",
    [
        ({"trial_id": ""}, r"metadata trial_id: required key missing or empty"),
        (
            {"task": "roCation"},
            r"metadata task: expected one of \['ROTATION', 'TRANSLATION', 'COMBINED', 'free'\] \(or empty\), "
            r"got 'roCation'",
        ),
        ({"seed": "2O16"}, r"metadata seed: expected an integer, got '2O16'"),
        ({"hand": "rigjt"}, r"metadata hand: expected one of \['right', 'left', 'both', 'unknown'\]"),
        ({"config_hash": "e44098f4ac87e92g"}, r"metadata config_hash: expected a hexadecimal hash"),
        ({"trial_id": "t\x01001"}, r"metadata trial_id: expected a name matching"),
        ({"comment": "path\x00done"}, r"metadata comment: expected text without control characters"),
        ({"end_reason": "path_dtne"}, r"metadata end_reason: expected text matching \(\?:path_done\|patience\)"),
        ({"dnd_reason": "path_done"}, r"metadata dnd_reason: not a contract key, and 'end_reason' is missing"),
        ({"force_ceiling": "rotation:11,0"}, r"metadata force_ceiling: expected text matching"),
        ({"bad key": "x"}, r"metadata bad key: expected a key of letters, digits"),
    ],
)
def test_metadata_outside_the_contract_is_refused(metadata, match):
    trial = make_trial(np.arange(10) * 10 * MS, metadata=metadata)
    with pytest.raises(TrialFormatError, match=rf"bad.mcap: {match}"):
        resample(trial, _cfg(), "bad.mcap")


def test_a_damaged_metadata_key_is_not_kept_as_an_extra_one():
    trial = make_trial(np.arange(10) * 10 * MS)
    meta = {("trial_iD" if k == "trial_id" else "tesk" if k == "task" else k): v for k, v in trial.metadata.items()}
    with pytest.raises(TrialFormatError, match=r"metadata trial_id: required key missing or empty"):
        resample(type(trial)(**{**trial.__dict__, "metadata": meta}), _cfg(), "bad.mcap")
    meta["trial_id"] = "t001"
    with pytest.raises(TrialFormatError, match=r"metadata tesk: not a contract key, and 'task' is missing: a damaged key\?"):
        resample(type(trial)(**{**trial.__dict__, "metadata": meta}), _cfg(), "bad.mcap")


def test_metadata_of_the_recordings_is_accepted():
    """Keys may be absent or empty ("not recorded"), except trial_id; the kuka2016 importer's and the simulator's values."""
    t = np.arange(10) * 10 * MS
    kuka = {
        "dataset": "kuka2016",
        "trial_id": "DataRecord",
        "task": "free",
        "condition": "unknown",
        "subject": "kuka2016",
        "hand": "unknown",
        "direction": "unknown",
        "speed": "self_selected",
        "seed": "",
        "config_hash": "",
        "software_version": "0.4.0",
        "robot_mode": "not recorded",
        "skipped_lines": "8011",
    }
    sim = {
        "dataset": "sim",
        "trial_id": "eval_combined_03",
        "task": "COMBINED",
        "condition": "closed_loop",
        "subject": "s01",
        "hand": "left",
        "direction": "back",
        "speed": "slow",
        "seed": "2016",
        "config_hash": "e44098f4ac87e924",
        "end_reason": "path_done,path_done",
        "servo_lag_s": "0.2491",
    }
    for metadata in (kuka, sim, {"trial_id": "x"}):
        trial = make_trial(t)
        frames = resample(type(trial)(**{**trial.__dict__, "metadata": metadata}), _cfg())
        assert frames["trial_id"][0] == metadata["trial_id"]


def test_wrench_beyond_the_plausibility_limits_is_refused():
    t = np.arange(10) * 10 * MS
    force, torque = np.zeros((10, 3)), np.zeros((10, 3))
    force[4] = [400.0, 300.0, 1.0]  # |F| = 500.001 N
    with pytest.raises(
        TrialFormatError,
        match=r"bad.mcap: /robot/wrench force: \|F\| = 500.001 N at message 4 \(t=40000000 ns\) "
        r"exceeds max_force_n=500 \(x=400, y=300, z=1\)",
    ):
        resample(make_trial(t, force, torque), _cfg(), "bad.mcap")
    assert resample(make_trial(t, force, torque), _cfg(max_force_n=600)).height == 3
    torque[9, 1] = 1.15e251
    with pytest.raises(TrialFormatError, match=r"/robot/wrench torque: \|T\| = 1.15e\+251 N·m at message 9 .* exceeds max_torque_nm=100"):
        resample(make_trial(t, force, torque), _cfg(max_force_n=600), "bad.mcap")


@pytest.mark.parametrize("value", [0, -5, float("nan"), float("inf"), True, "500"])
def test_dataset_config_refuses_bad_limits(value):
    from pipeline.core.errors import ConfigError

    with pytest.raises(ConfigError, match=r"datasets.test.max_torque_nm: expected"):
        DatasetConfig.from_dict("test", {"max_torque_nm": value})


def test_dataset_config_limits_default_to_500_n_and_100_nm():
    cfg = DatasetConfig.from_dict("test", {})
    assert (cfg.max_force_n, cfg.max_torque_nm, cfg.max_position_m) == (500.0, 100.0, 10.0)


def test_pose_beyond_the_plausibility_limit_is_refused():
    # A flipped exponent in a position (x = 1e250 m) was accepted; a real arm stays within ~1 m.
    from pipeline.core.trial import PoseSeries

    t = np.arange(10) * 10 * MS
    trial = make_trial(t)
    x = np.linspace(0, 1, 10)
    x[6] = 1e250
    bad = type(trial)(**{**trial.__dict__, "pose": PoseSeries.planar(t, x, np.zeros(10), np.zeros(10))})
    with pytest.raises(
        TrialFormatError,
        match=r"bad.mcap: /robot/pose position: \|p\| = 1e\+250 m at message 6 .* "
        r"exceeds max_position_m=10",
    ):
        resample(bad, _cfg(), "bad.mcap")
    x[6] = 20.0
    ok = type(trial)(**{**trial.__dict__, "pose": PoseSeries.planar(t, x, np.zeros(10), np.zeros(10))})
    assert resample(ok, _cfg(max_position_m=25)).height == 3


@pytest.mark.parametrize(
    "values, times, match",
    [
        (
            ("rotation", "rotation\x00"),
            (0, 5),
            r"/intent/predicted/hmm2: expected one of \['impedance', 'rotation', 'translation'\], "
            r"got 'rotation\\x00' at message 1 \(t=50000000 ns\)",
        ),
        (("rotation", "roCation"), (0, 5), r"/intent/predicted/hmm2: expected one of .*, got 'roCation' at message 1"),
        (("rotation", "translation"), (5, 0), r"/intent/predicted/hmm2: time goes backwards at message 1"),
    ],
)
def test_predicted_labels_are_checked_like_mode_and_intent(values, times, match):
    from pipeline.core.trial import LabelSeries

    t = np.arange(10) * 10 * MS
    predicted = {"hmm2": LabelSeries(np.array(times, dtype=np.int64) * 10 * MS, values)}
    with pytest.raises(TrialFormatError, match=rf"bad.mcap: {match}"):
        resample(make_trial(t, predicted=predicted), _cfg(), "bad.mcap")


@pytest.mark.parametrize(
    "quaternion, match",
    [
        ((0.0, 0.0, np.nan, 1.0), r"/robot/pose orientation: expected finite values, got \[0.0, 0.0, nan, 1.0\] at message 6"),
        ((0.0, 0.0, 0.0, 1.25), r"/robot/pose orientation: expected a unit quaternion, got norm 1.25 .* at message 6"),
    ],
)
def test_a_pose_that_is_not_one_is_refused(quaternion, match):
    from pipeline.core.trial import PoseSeries

    t = np.arange(10) * 10 * MS
    trial = make_trial(t)
    orientation = trial.pose.orientation.copy()
    orientation[6] = quaternion
    pose = PoseSeries(t, trial.pose.position, orientation)
    with pytest.raises(TrialFormatError, match=rf"bad.mcap: {match}"):
        resample(type(trial)(**{**trial.__dict__, "pose": pose}), _cfg(), "bad.mcap")


def _with_joints(trial, t, names, position):
    from pipeline.core.trial import JointSeries

    return type(trial)(**{**trial.__dict__, "joints": JointSeries(t, names, position)})


_TY = {"calibration": {"ty_correction": "running2hmms", "joint7_name": "J7"}}


def test_joint_states_in_another_order_are_read_by_name(tmp_path, rng):
    """A JointState whose names come in another order after the first message: J7 is still J7 (it was J1)."""
    from mcap.writer import CompressionType

    from pipeline.io import mcap_messages, mcap_writer
    from pipeline.core.trial import DEFAULT_TOPICS

    t = np.arange(0, 1000, 10) * MS
    j = np.column_stack([rng.uniform(-1, 1, len(t)), rng.uniform(-2, 0.5, len(t))])  # J1, J7
    trial = make_trial(t, rng.normal(size=(len(t), 3)), rng.normal(size=(len(t), 3)))
    write_trial(tmp_path / "ordered.mcap", _with_joints(trial, t, ("J1", "J7"), j))
    payloads = mcap_messages.encode_joint_states(t, ("J1", "J7"), j)
    swapped = mcap_messages.encode_joint_states(t, ("J7", "J1"), j[:, ::-1])
    payloads[40:] = swapped[40:]  # same size: the names and positions change places from message 40 on
    with open(tmp_path / "swapped.mcap", "wb") as f:
        writer = mcap_writer.TrialWriter(f, dict(DEFAULT_TOPICS), CompressionType.ZSTD)
        writer.write_metadata("trial", dict(trial.metadata))
        mcap_writer._write_stamped(writer, DEFAULT_TOPICS["wrench"], "geometry_msgs/msg/WrenchStamped", trial.wrench)
        mcap_writer._write_stamped(writer, DEFAULT_TOPICS["pose"], "geometry_msgs/msg/PoseStamped", trial.pose)
        writer.write_dict(DEFAULT_TOPICS["mode"], "std_msgs/msg/String", 0, {"data": "impedance"})
        writer.write_dict(DEFAULT_TOPICS["intent"], "std_msgs/msg/String", 0, {"data": "rest"})
        writer.write_payloads(DEFAULT_TOPICS["joints"], "sensor_msgs/msg/JointState", t, payloads)
        writer.finish()
    ordered = run([tmp_path / "ordered.mcap"], tmp_path / "a.parquet", _cfg(**_TY))
    back = run([tmp_path / "swapped.mcap"], tmp_path / "b.parquet", _cfg(**_TY))
    assert back.equals(ordered)
    assert not resample(make_trial(t, trial.wrench.force, trial.wrench.torque), _cfg()).equals(ordered)  # ty corrected


@pytest.mark.parametrize(
    "case, match",
    [
        ("nan", r"/robot/joint_states J7: expected a finite joint angle within ±2π rad, got nan at message 3 \(t=30000000 ns\)"),
        ("absurd", r"/robot/joint_states J7: expected a finite joint angle within ±2π rad, got 1e\+200 at message 3"),
        ("backwards", r"/robot/joint_states: time goes backwards at message 3"),
        ("missing", r"/robot/joint_states: calibration needs joint 'J7', not recorded"),
    ],
)
def test_the_calibration_joint_is_checked(case, match):
    t = np.arange(10) * 10 * MS
    position = np.zeros((10, 2))
    joint_t = t.copy()
    names = ("J1", "J7")
    if case == "nan":
        position[3, 1] = np.nan
    elif case == "absurd":
        position[3, 1] = 1e200
    elif case == "backwards":
        joint_t[3] = joint_t[1]
    elif case == "missing":
        names = ("J1", "J6")
    trial = _with_joints(make_trial(t), joint_t, names, position)
    with pytest.raises(TrialFormatError, match=rf"bad.mcap: {match}"):
        resample(trial, _cfg(**_TY), "bad.mcap")


# ----------------------------------------------------------------------------- files without trial metadata


def _bag_without_trial_record(path):
    """A trial file as a ROS 2 bag is: wrench and pose, no 'trial' Metadata record."""
    from pipeline.io.mcap_writer import TrialWriter, _write_stamped
    from pipeline.core.trial import DEFAULT_TOPICS

    trial = make_trial(np.arange(0, 1000, 10) * MS)
    with open(path, "wb") as f:
        writer = TrialWriter(f, dict(DEFAULT_TOPICS))
        _write_stamped(writer, DEFAULT_TOPICS["wrench"], "geometry_msgs/msg/WrenchStamped", trial.wrench)
        _write_stamped(writer, DEFAULT_TOPICS["pose"], "geometry_msgs/msg/PoseStamped", trial.pose)
        writer.finish()


def test_a_file_without_trial_metadata_takes_it_from_the_dataset_config(tmp_path, caplog):
    bag = tmp_path / "session_03.mcap"
    _bag_without_trial_record(bag)
    with pytest.raises(TrialFormatError, match="expected a Metadata record named 'trial' .*trial_metadata"):
        run([bag], tmp_path / "a" / "frames.parquet", _cfg())
    cfg = _cfg(trial_metadata={"task": "ROTATION", "subject": "p07", "condition": "impedance"})
    with caplog.at_level("WARNING"):
        frames = run([bag], tmp_path / "b" / "frames.parquet", cfg)
    assert set(frames["trial_id"].to_list()) == {"session_03"}
    assert frames["task"][0] == "ROTATION" and frames["subject"][0] == "p07"
    assert frames["meta_metadata_from"][0] == "config"
    assert "no 'trial' Metadata record" in caplog.text and "session_03" in caplog.text


@pytest.mark.parametrize(
    "section, key",
    [({"trial_id": "x"}, "trial_metadata.trial_id"), ({"task": "ROTATIOM"}, "trial_metadata.task"), ({"seed": 7}, "trial_metadata.seed")],
)
def test_trial_metadata_in_the_config_is_validated(section, key):
    from pipeline.core.errors import ConfigError

    with pytest.raises(ConfigError, match=key):
        _cfg(trial_metadata=section)


T0_EPOCH = 1_700_000_000_000_000_000


def _rosbags_bag(folder: Path, wrench_topic: str, pose_topic: str, wrench_delay_ms=None, n: int = 100) -> None:
    """A rosbag2 folder (metadata.yaml + MCAP storage) written by rosbags, an independent writer:
    ``n`` wrench and pose messages stamped 10 ms apart from a Unix-epoch time, fx = message index;
    the wrench logged ``wrench_delay_ms[i]`` after its stamp (default 0); no 'trial' record."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    stamped_wrench, stamped_pose = types["geometry_msgs/msg/WrenchStamped"], types["geometry_msgs/msg/PoseStamped"]
    header, time = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    vector, wrench = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Wrench"]
    pose, point, quaternion = types["geometry_msgs/msg/Pose"], types["geometry_msgs/msg/Point"], types["geometry_msgs/msg/Quaternion"]
    delays = np.zeros(n, dtype=np.int64) if wrench_delay_ms is None else np.asarray(wrench_delay_ms)
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        wrench_conn = writer.add_connection(wrench_topic, stamped_wrench.__msgtype__, typestore=store)
        pose_conn = writer.add_connection(pose_topic, stamped_pose.__msgtype__, typestore=store)
        for i in range(n):
            t = T0_EPOCH + i * 10 * MS
            h = header(stamp=time(sec=t // 10**9, nanosec=t % 10**9), frame_id="flange")
            msg = stamped_wrench(header=h, wrench=wrench(force=vector(x=float(i), y=2.0, z=3.0), torque=vector(x=0.1, y=0.2, z=0.3)))
            writer.write(wrench_conn, t + int(delays[i]) * MS, store.serialize_cdr(msg, stamped_wrench.__msgtype__))
            msg = stamped_pose(
                header=h, pose=pose(position=point(x=0.001 * i, y=0.0, z=0.6), orientation=quaternion(x=0.0, y=0.0, z=0.0, w=1.0))
            )
            writer.write(pose_conn, t, store.serialize_cdr(msg, stamped_pose.__msgtype__))


def test_a_real_ros2_bag_written_by_rosbags_ingests_by_config_alone(tmp_path):
    """A real rosbag2 bag: Unix-epoch times, header stamps, no 'trial' record; the dataset's config
    supplies the metadata."""
    folder = tmp_path / "session_a"
    _rosbags_bag(folder, "/robot/wrench", "/robot/pose")
    bags = sorted(folder.glob("*.mcap"))
    assert len(bags) == 1 and (folder / "metadata.yaml").exists()
    frames = run(bags, tmp_path / "frames.parquet", _cfg(trial_metadata={"task": "TRANSLATION", "subject": "p01"}))
    assert frames.height == 25 and set(frames["trial_id"].to_list()) == {bags[0].stem}
    # causal: each 40 ms tick takes the latest 10 ms sample at or before it
    np.testing.assert_array_equal(frames["fx"].to_numpy(), np.arange(0, 100, 4, dtype=float))
    assert frames["task"][0] == "TRANSLATION" and frames["meta_metadata_from"][0] == "config"


def test_header_stamp_time_base_takes_the_sensor_clock(tmp_path):
    """A bag whose wrench is logged 3-9 ms after its header stamp (rosbags writes it): with
    time_base header_stamp the ticks follow the stamps, with log_time the logger's clock."""
    folder = tmp_path / "session_b"
    delay_ms = np.random.default_rng(1).integers(3, 10, size=100)  # < 10 ms apart: log times stay increasing
    _rosbags_bag(folder, "/ft_sensor/wrench", "/iiwa/ee_pose", delay_ms)
    bags = sorted(folder.glob("*.mcap"))
    topics = {"wrench": "/ft_sensor/wrench", "pose": "/iiwa/ee_pose"}
    meta = {"task": "TRANSLATION"}
    by_stamp = run(bags, tmp_path / "a.parquet", _cfg(trial_metadata=meta, topics=topics, time_base="header_stamp"))
    by_log = run(bags, tmp_path / "b.parquet", _cfg(trial_metadata=meta, topics=topics))
    # the stamps are exactly 10 ms apart: every 40 ms tick takes sample 4k
    np.testing.assert_array_equal(by_stamp["fx"].to_numpy(), np.arange(0, 100, 4, dtype=float))
    # by log time the grid starts at the first message's log time, and the samples the ticks take follow the delays
    log_ns = T0_EPOCH + np.arange(100) * 10 * MS + delay_ms * MS
    grid = log_ns[0] + 40 * MS * np.arange((log_ns[-1] - log_ns[0]) // (40 * MS) + 1)
    expected = np.searchsorted(log_ns, grid, side="right") - 1
    np.testing.assert_array_equal(by_log["fx"].to_numpy(), expected.astype(float))
    assert not np.array_equal(by_log["fx"].to_numpy()[:20], by_stamp["fx"].to_numpy()[:20])
    import pyarrow.parquet as pq

    assert pq.read_schema(tmp_path / "a.parquet").metadata[b"time_base"] == b"header_stamp"


def test_time_base_is_validated():
    from pipeline.core.errors import ConfigError

    with pytest.raises(ConfigError, match="time_base: expected log_time or header_stamp, got 'sensor'"):
        _cfg(time_base="sensor")


def test_messages_written_late_are_read_in_log_time_order(tmp_path):
    """A bag may write some wrench messages late (log time going back in file order): read in log-time
    order the file is fine, and gives the frames of the same trial written in order."""
    from pipeline.io.mcap_writer import TrialWriter, _write_stamped
    from pipeline.core.trial import DEFAULT_TOPICS, WrenchSeries

    t = np.arange(0, 1000, 10) * MS
    trial = make_trial(t, force=np.column_stack([np.arange(100.0), np.zeros(100), np.zeros(100)]))
    in_order = tmp_path / "in_order.mcap"
    write_trial(in_order, trial)
    late = tmp_path / "late.mcap"
    w = trial.wrench
    early_rows, late_rows = np.r_[0:50, 60:100], np.r_[50:60]
    with open(late, "wb") as f:
        writer = TrialWriter(f, dict(DEFAULT_TOPICS))
        writer.write_metadata("trial", dict(trial.metadata))
        for rows in (early_rows, late_rows):  # messages 50-59 come after 99 in the file
            _write_stamped(
                writer,
                DEFAULT_TOPICS["wrench"],
                "geometry_msgs/msg/WrenchStamped",
                WrenchSeries(w.t_ns[rows], w.force[rows], w.torque[rows]),
            )
        _write_stamped(writer, DEFAULT_TOPICS["pose"], "geometry_msgs/msg/PoseStamped", trial.pose)
        writer.finish()
    a = run([in_order], tmp_path / "a" / "frames.parquet", _cfg())
    b = run([late], tmp_path / "b" / "frames.parquet", _cfg())
    columns = ["tick", "t_s", "fx", "fy", "fz", "tx", "ty", "tz", "x", "y", "yaw"]  # (the hand-written file has no labels)
    assert a.select(columns).equals(b.select(columns))
    np.testing.assert_array_equal(b["fx"].to_numpy(), np.arange(0, 100, 4, dtype=float))
