"""Rerun recordings: entities, row counts and values read back with RrdReader; content determinism; the edge."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import polars as pl
import pytest

from conftest import make_trial
from pipeline.report import recording, recording_readback, recording_view
from pipeline.core.config import DatasetConfig
from pipeline.core.errors import TrialFormatError
from pipeline.core.fileio import write_parquet
from pipeline.io.ingest import resample
from pipeline.io.ingest import run as ingest_run
from pipeline.io.mcap_trial import read_trial
from pipeline.io.mcap_writer import write_trial
from pipeline.core.trial import PoseSeries, WrenchSeries

MS = 1_000_000
T0 = 250 * MS  # the trial clock does not start at 0: sim_time must


def _sim_trial(rng, trial_id="t001", seconds=6.0, yaw=np.pi / 2):
    """A simulated-looking trial at 100 Hz: the flange turned by ``yaw``, board pose and the person's force."""
    n = int(seconds * 100)
    t = T0 + np.arange(n, dtype=np.int64) * 10 * MS
    force = rng.normal(size=(n, 3)) + [5.0, 0.0, 0.0]
    trial = make_trial(
        t,
        force=force,
        torque=rng.normal(size=(n, 3)),
        trial_id=trial_id,
        intents=(("rest", T0), ("rotation", T0 + 1000 * MS), ("translation", T0 + 3000 * MS)),
        modes=(("impedance", T0), ("rotation", T0 + 2000 * MS)),
    )
    x, y = np.linspace(0.0, 0.3, n), np.zeros(n)
    yaws = np.full(n, yaw)
    pose = PoseSeries.planar(t, x, y, yaws, z=0.8)
    half = recording_view.BOARD_SIZE_M[0] / 2
    board = PoseSeries.planar(t, x + half * np.cos(yaws), y + half * np.sin(yaws), yaws, z=0.8)
    human = WrenchSeries(t, np.tile([0.0, 2.0, 0.0], (n, 1)), np.zeros((n, 3)), frame_id="world")
    return dataclasses.replace(trial, pose=pose, object_pose=board, human_wrench=human)


def _predictions(frames: pl.DataFrame, method="4HMMs", with_ll=True) -> pl.DataFrame:
    ticks = frames["tick"].to_numpy()
    ll = np.where(ticks % 50 < 25, 1.0, -1.0)
    nan = np.full(len(ticks), np.nan)
    return pl.DataFrame(
        {
            "method": [method] * len(ticks),
            "trial_id": frames["trial_id"],
            "tick": frames["tick"],
            "t_s": frames["t_s"],
            "predicted": np.where(ll > 0, "rotation", "translation"),
            "truth": frames["intent"].cast(pl.String),
            "ll_rotation": ll - 40.0 if with_ll else nan,
            "ll_translation": -ll - 40.0 if with_ll else nan,
        }
    )


@pytest.fixture
def sim(rng):
    trial = _sim_trial(rng)
    frames = resample(trial, DatasetConfig.from_dict("test", {}))
    return trial, frames, _predictions(frames)


TICK_ENTITIES = [
    "/decision/intent",
    "/decision/predicted",
    "/likelihood/rotation",
    "/likelihood/translation",
    "/mode",
    "/world/force_robot",
    "/world/trail/grip_person",
    "/world/trail/grip_robot",
    "/wrench/fx",
    "/wrench/fy",
    "/wrench/ty",
    "/wrench/tz",
]
POSE_ENTITIES = ["/world/board", "/world/force_person", "/world/grip_person", "/world/grip_robot"]


def test_recording_reads_back_with_entities_rows_and_values(tmp_path, sim):
    trial, frames, predictions = sim
    path = recording.write_recording(tmp_path / "t001.rrd", trial, frames, predictions, "4HMMs")
    summary = recording_readback.read_back_summary(path)

    assert summary["application_id"] == "comanip_intent"
    assert summary["recording_id"] == recording.recording_id("t001", "4HMMs")
    assert summary["n_blueprints"] == 1
    assert sorted(summary["entities"]) == sorted(TICK_ENTITIES + POSE_ENTITIES)
    for entity in TICK_ENTITIES:
        assert summary["entities"][entity]["rows"] == frames.height, entity
    for entity in POSE_ENTITIES:
        assert summary["entities"][entity]["rows"] == len(trial.pose), entity
    # Only the two timelines of the data: no log_time / log_tick.
    assert summary["timelines"] == ["sim_time", "tick"]
    assert all(e["timelines"] == ["sim_time", "tick"] for e in summary["entities"].values())
    assert {"/world", "/world/board", "/world/path/grip_robot", "/world/path/grip_person"} <= set(summary["static_entities"])

    ticks, fx = recording_readback.read_column(path, "/wrench/fx", "Scalars:scalars")
    np.testing.assert_array_equal(ticks, frames["tick"].to_numpy())
    np.testing.assert_allclose([v[0] for v in fx], frames["fx"].to_numpy())
    # sim_time is the frames' t_s (seconds from the first wrench sample), not the trial clock.
    times, _ = recording_readback.read_column(path, "/wrench/fx", "Scalars:scalars", timeline="sim_time")
    np.testing.assert_allclose(times / 1e9, frames["t_s"].to_numpy(), atol=1e-9)

    _, decided = recording_readback.read_column(path, "/decision/predicted", "Scalars:scalars")
    expected = np.where(predictions["predicted"].to_numpy() == "rotation", 1.0, 0.0)
    np.testing.assert_array_equal([v[0] for v in decided], expected)
    _, intent = recording_readback.read_column(path, "/decision/intent", "Scalars:scalars")
    intent = np.array([v[0] for v in intent])
    assert np.isnan(intent[0]) and intent[30] == 1.0 and intent[-1] == 0.0  # rest, rotation, translation


def test_sensed_force_is_rotated_into_the_world_by_the_flange_yaw(tmp_path, sim):
    trial, frames, predictions = sim  # flange yaw = 90°: flange +x is world +y
    path = recording.write_recording(tmp_path / "t.rrd", trial, frames, predictions, "4HMMs")
    _, vectors = recording_readback.read_column(path, "/world/force_robot", "Arrows3D:vectors")
    vectors = np.array([v[0] for v in vectors])
    scale = recording.FORCE_SCALE_M_PER_N
    np.testing.assert_allclose(vectors[:, 1], scale * frames["fx"].to_numpy(), atol=1e-6)
    np.testing.assert_allclose(vectors[:, 0], -scale * frames["fy"].to_numpy(), atol=1e-6)
    _, origins = recording_readback.read_column(path, "/world/force_person", "Arrows3D:origins")
    half = recording_view.BOARD_SIZE_M[0]
    # H is the far end of the board: R + 0.571 m along world +y.
    np.testing.assert_allclose(origins[0][0], [0.0, half, 0.8], atol=1e-6)


def test_board_is_placed_from_the_flange_pose_without_object_pose(tmp_path, rng):
    trial = dataclasses.replace(_sim_trial(rng, yaw=0.3), object_pose=None, human_wrench=None)
    frames = resample(trial, DatasetConfig.from_dict("test", {}))
    path = recording.write_recording(tmp_path / "t.rrd", trial, frames)
    summary = recording_readback.read_back_summary(path)
    assert "/world/force_person" not in summary["entities"]
    assert "/likelihood/rotation" not in summary["entities"] and "/decision/predicted" not in summary["entities"]
    assert summary["properties"]["replay"]["scene_source"] == "flange pose"
    _, centres = recording_readback.read_column(path, "/world/board", "Transform3D:translation")
    _, persons = recording_readback.read_column(path, "/world/grip_person", "Points3D:positions")
    direction = np.array([np.cos(0.3), np.sin(0.3), 0.0])
    start = trial.pose.position[0]
    np.testing.assert_allclose(centres[0][0], start + 0.571 / 2 * direction, atol=1e-6)
    np.testing.assert_allclose(persons[0][0], start + 0.571 * direction, atol=1e-6)


def test_frames_alone_draw_the_scene_at_25_hz(tmp_path, sim):
    _, frames, predictions = sim
    path = recording.write_recording(tmp_path / "t.rrd", None, frames, predictions, "4HMMs")
    summary = recording_readback.read_back_summary(path)
    assert summary["entities"]["/world/grip_robot"]["rows"] == frames.height
    assert summary["properties"]["trial"]["task"] == "ROTATION"  # from the frames' metadata columns
    _, positions = recording_readback.read_column(path, "/world/grip_robot", "Points3D:positions")
    np.testing.assert_allclose(positions[-1][0][:2], frames.select("x", "y").row(-1), atol=1e-6)


def test_method_without_likelihood_draws_none(tmp_path, sim):
    trial, frames, _ = sim
    path = recording.write_recording(tmp_path / "t.rrd", trial, frames, _predictions(frames, "SwitchFunc", False), "SwitchFunc")
    entities = recording_readback.read_back_summary(path)["entities"]
    assert "/likelihood/rotation" not in entities and entities["/decision/predicted"]["rows"] == frames.height


def test_metadata_are_recording_properties(tmp_path, sim):
    trial, frames, predictions = sim
    path = recording.write_recording(tmp_path / "t.rrd", trial, frames, predictions, "4HMMs")
    properties = recording_readback.read_back_summary(path)["properties"]
    assert properties["recording"]["RecordingInfo:name"] == "t001 · 4HMMs"
    assert properties["trial"] == trial.metadata
    assert properties["replay"]["method"] == "4HMMs" and properties["replay"]["n_ticks"] == frames.height


def test_blueprint_lays_out_the_plane_and_the_thesis_series(tmp_path, sim):
    trial, frames, predictions = sim
    path = recording.write_recording(tmp_path / "t.rrd", trial, frames, predictions, "4HMMs")
    layout = recording_readback.blueprint_layout(path)

    def views(node):
        if "view" in node:
            return [(node["view"], node["origin"])]
        return [v for child in node["contents"] for v in views(child)]

    assert views(layout["root"]) == [
        ("3D", "/world"),
        ("TimeSeries", "/mode"),
        ("TimeSeries", "/wrench/fx"),
        ("TimeSeries", "/wrench/fy"),
        ("TimeSeries", "/wrench/tz"),
        ("TimeSeries", "/wrench/ty"),
        ("TimeSeries", "/likelihood"),
        ("TimeSeries", "/decision"),
    ]
    assert layout["root"]["kind"] == "Horizontal"
    assert layout["time_panel"]["TimePanelBlueprint:timeline"] == ["sim_time"]


def test_two_writes_of_the_same_input_have_the_same_content(tmp_path, sim):
    """Bytes differ (rerun's random chunk/row ids and blueprint ids, see the module docstring); content does not."""
    trial, frames, predictions = sim
    first = recording.write_recording(tmp_path / "a.rrd", trial, frames, predictions, "4HMMs")
    second = recording.write_recording(tmp_path / "b.rrd", trial, frames, predictions, "4HMMs")
    assert recording_readback.read_back_summary(first) == recording_readback.read_back_summary(second)
    assert recording_readback.content_digest(first) == recording_readback.content_digest(second)
    # ... and the digest does see a change of one value.
    changed = frames.with_columns(pl.when(pl.col("tick") == 7).then(pl.col("ty") + 1e-3).otherwise(pl.col("ty")).alias("ty"))
    third = recording.write_recording(tmp_path / "c.rrd", trial, changed, predictions, "4HMMs")
    assert recording_readback.content_digest(third) != recording_readback.content_digest(first)


def test_a_failed_write_leaves_nothing_behind(tmp_path, sim, monkeypatch):
    trial, frames, predictions = sim
    target = tmp_path / "t.rrd"

    def broken(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(recording, "log_mode", broken)
    with pytest.raises(RuntimeError):
        recording.write_recording(target, trial, frames, predictions, "4HMMs")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda f, p: (f.drop("fy"), p), "frames lack column"),
        (lambda f, p: (f, p.with_columns(pl.lit("rest").alias("predicted"))), "predictions.predicted"),
        (lambda f, p: (f, p.with_columns(pl.lit("t999").alias("trial_id"))), "predictions.trial_id"),
    ],
)
def test_bad_input_is_refused_before_writing(tmp_path, sim, change, message):
    trial, frames, predictions = sim
    frames, predictions = change(frames, predictions)
    with pytest.raises(ValueError, match=message):
        recording.write_recording(tmp_path / "t.rrd", trial, frames, predictions, "4HMMs")
    assert list(tmp_path.iterdir()) == []


def test_run_writes_one_rrd_per_trial(tmp_path, rng):
    cfg = DatasetConfig.from_dict("test", {})
    mcaps = []
    for trial_id in ("t001", "t002"):
        path = tmp_path / "raw" / f"{trial_id}.mcap"
        path.parent.mkdir(exist_ok=True)
        write_trial(path, _sim_trial(rng, trial_id, seconds=3.0))
        mcaps.append(path)
    frames = ingest_run(mcaps, tmp_path / "frames.parquet", cfg)
    predictions = pl.concat([_predictions(frames.filter(pl.col("trial_id") == t)) for t in ("t001", "t002")])
    write_parquet(predictions, tmp_path / "predictions.parquet", {"contract": "predictions"})

    out = tmp_path / "rerun" / "4HMMs"
    written = recording.run(mcaps, tmp_path / "frames.parquet", tmp_path / "predictions.parquet", out, "4HMMs")
    assert [p.name for p in written] == ["t001.rrd", "t002.rrd"]
    assert sorted(p.name for p in out.iterdir()) == ["t001.rrd", "t002.rrd"]  # no temporary files left
    for path, trial_id in zip(written, ("t001", "t002")):
        summary = recording_readback.read_back_summary(path)
        assert summary["recording_id"] == recording.recording_id(trial_id, "4HMMs")
        n_ticks = frames.filter(pl.col("trial_id") == trial_id).height
        assert summary["entities"]["/wrench/fx"]["rows"] == n_ticks
        assert summary["entities"]["/world/grip_robot"]["rows"] == len(read_trial(mcaps[0]).pose)
        sources = json.loads(summary["properties"]["replay"]["sources"])
        assert sorted(sources) == sorted([f"{trial_id}.mcap", "frames.parquet", "predictions.parquet"])

    with pytest.raises(TrialFormatError, match="expected rows of method 'SwitchFunc'"):
        recording.run(mcaps, tmp_path / "frames.parquet", tmp_path / "predictions.parquet", out, "SwitchFunc")
    write_parquet(predictions.filter(pl.col("trial_id") == "t001"), tmp_path / "only_t001.parquet", {})
    with pytest.raises(TrialFormatError, match="predictions of '4HMMs' for trial 't002'"):
        recording.run(mcaps, tmp_path / "frames.parquet", tmp_path / "only_t001.parquet", tmp_path / "x", "4HMMs")


# --------------------------------------------------------------------------------------------
# As a reviewer opens them: each checked in the real viewer once, here by what it rests on.

DARK_PLOT = (18, 18, 18)  # the viewer's plot background (0.41, dark theme), measured on a screenshot


def _static(path, entity, component):
    """The last static value of one component of ``entity`` (None when it has none)."""
    from rerun.chunk import RrdReader

    found = None
    for chunk in RrdReader(path).stream().filter(content=entity, is_static=True).to_chunks():
        batch = chunk.to_record_batch()
        if component in batch.schema.names:
            found = batch.column(component).to_pylist()[-1]
    return found


def _rgb(packed: int) -> tuple[int, int, int]:
    return (packed >> 24) & 0xFF, (packed >> 16) & 0xFF, (packed >> 8) & 0xFF


def _luminance(rgb) -> float:
    """WCAG relative luminance of an sRGB colour."""
    c = np.asarray(rgb, dtype=float) / 255
    c = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return float(c @ [0.2126, 0.7152, 0.0722])


def _contrast(a, b) -> float:
    la, lb = sorted((_luminance(a), _luminance(b)), reverse=True)
    return (la + 0.05) / (lb + 0.05)


def _views(node):
    if "view" in node:
        return [node]
    return [v for child in node["contents"] for v in _views(child)]


def _view(path, origin):
    found = [v for v in _views(recording_readback.blueprint_layout(path)["root"]) if v["origin"] == origin]
    return found[0] if found else None


def _eye(path) -> recording_view.Eye:
    props = _view(path, "/world")["properties"]["EyeControls3D"]
    return recording_view.Eye(
        tuple(props["EyeControls3D:position"][0]), tuple(props["EyeControls3D:look_target"][0]), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    )


def _kuka_like(frames: pl.DataFrame) -> pl.DataFrame:
    """Frames as the real 2016 log gives them: no mode, no intent, two online decisions."""
    ticks = frames["tick"].to_numpy()
    return frames.with_columns(
        pl.lit("unknown").alias("mode"),
        pl.lit("unknown").alias("intent"),
        pl.Series("predicted_hmm2", np.where(ticks % 40 < 20, "rotation", "translation")),
        pl.Series("predicted_switchfunc", np.where(ticks % 30 < 10, "translation", "rotation")),
    )


@pytest.mark.parametrize("x_end, yaw", [(0.3, np.pi / 2), (1.5, 0.0)])
def test_the_3d_eye_frames_both_grips_paths_the_board_and_the_force_arrows(tmp_path, rng, x_end, yaw):
    trial = _sim_trial(rng, yaw=yaw)
    n = len(trial.pose)
    x = np.linspace(0.0, x_end, n)
    y = 0.4 * np.sin(np.linspace(0, np.pi, n))
    half = recording_view.BOARD_SIZE_M[0] / 2
    yaws = np.full(n, yaw)
    trial = dataclasses.replace(
        trial,
        pose=PoseSeries.planar(trial.pose.t_ns, x, y, yaws, z=0.8),
        object_pose=PoseSeries.planar(trial.pose.t_ns, x + half * np.cos(yaws), y + half * np.sin(yaws), yaws, z=0.8),
    )
    frames = resample(trial, DatasetConfig.from_dict("test", {}))
    path = recording.write_recording(tmp_path / "t.rrd", trial, frames, _predictions(frames), "4HMMs")
    eye = _eye(path)

    robot = np.array(_static(path, "/world/path/grip_robot", "LineStrips3D:strips")[0])
    person = np.array(_static(path, "/world/path/grip_person", "LineStrips3D:strips")[0])
    _, origins = recording_readback.read_column(path, "/world/force_robot", "Arrows3D:origins")
    _, vectors = recording_readback.read_column(path, "/world/force_robot", "Arrows3D:vectors")
    tips = np.array([o[0] for o in origins]) + np.array([v[0] for v in vectors])
    assert len(robot) == len(person) == frames.height
    assert np.ptp(robot[:, 0]) > 0.9 * x_end  # the paths are the whole trial's
    assert recording_view.in_frame(eye, robot).all() and recording_view.in_frame(eye, person).all()
    assert recording_view.in_frame(eye, tips).mean() >= 0.99
    # ... looking at the scene's middle, from above, and no farther than it needs (the scene fills the view).
    centre = (np.vstack([robot, person]).min(axis=0) + np.vstack([robot, person]).max(axis=0)) / 2
    assert np.linalg.norm(np.subtract(eye.look_target, centre)) < 0.25 * np.ptp(np.vstack([robot, person]), axis=0).max()
    assert eye.position[2] > eye.look_target[2]
    assert not recording_view.in_frame(eye, centre + 2.5 * (np.vstack([robot, person]) - centre)).all()


def test_in_frame_refuses_points_outside_the_view_and_behind_the_eye():
    eye = recording_view.scene_eye(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]]))
    target, position = np.array(eye.look_target), np.array(eye.position)
    assert recording_view.in_frame(eye, target[None]).all()
    assert not recording_view.in_frame(eye, (position + (position - target))[None]).any()  # behind
    right = np.cross(target - position, (0, 0, 1))
    assert not recording_view.in_frame(eye, (target + 10 * right)[None]).any()  # far to the side


def test_a_method_without_likelihoods_has_no_likelihood_view(tmp_path, sim):
    trial, frames, predictions = sim
    with_ll = recording.write_recording(tmp_path / "a.rrd", trial, frames, predictions, "4HMMs")
    switchfunc = recording.write_recording(tmp_path / "b.rrd", trial, frames, _predictions(frames, "SwitchFunc", False), "SwitchFunc")
    assert _view(with_ll, "/likelihood") is not None
    assert _view(switchfunc, "/likelihood") is None
    assert not any(e.startswith("/likelihood") for e in recording_readback.read_back_summary(switchfunc)["entities"])


def test_every_series_is_readable_on_the_dark_plots_the_intent_most(tmp_path, sim):
    trial, frames, predictions = sim
    path = recording.write_recording(
        tmp_path / "t.rrd", trial, _kuka_like(frames).with_columns(frames["mode"], frames["intent"]), predictions, "4HMMs"
    )
    series = [
        e for e in recording_readback.read_back_summary(path)["entities"] if e.startswith(("/wrench", "/likelihood", "/decision", "/mode"))
    ]
    assert len(series) == 11
    for entity in series:
        (packed,) = _static(path, entity, "SeriesLines:colors")
        assert _contrast(_rgb(packed), DARK_PLOT) >= 3.0, entity
    (intent,) = _static(path, "/decision/intent", "SeriesLines:colors")
    assert _contrast(_rgb(intent), DARK_PLOT) >= 10.0 and _luminance(_rgb(intent)) > 0.5


def test_each_decision_has_its_own_colour(tmp_path, sim):
    trial, frames, predictions = sim
    path = recording.write_recording(
        tmp_path / "t.rrd", trial, _kuka_like(frames).with_columns(frames["intent"]), _predictions(frames, "2HMMs_RotTra"), "2HMMs_RotTra"
    )
    entities = ["/decision/intent", "/decision/predicted", "/decision/online_hmm2", "/decision/online_switchfunc"]
    colours = {e: _rgb(_static(path, e, "SeriesLines:colors")[0]) for e in entities}
    names = {e: _static(path, e, "SeriesLines:names")[0] for e in entities}
    assert names["/decision/online_hmm2"] == "decision on the robot (hmm2)"
    for i, a in enumerate(entities):
        for b in entities[i + 1 :]:
            assert np.linalg.norm(np.subtract(colours[a], colours[b])) > 80, (a, b, colours[a], colours[b])


def test_a_series_not_recorded_is_said_not_drawn_empty(tmp_path, sim):
    trial, frames, predictions = sim
    path = recording.write_recording(tmp_path / "t.rrd", trial, _kuka_like(frames), _predictions(frames, "2HMMs_RotTra"), "2HMMs_RotTra")
    summary = recording_readback.read_back_summary(path)
    assert "/mode" not in summary["entities"] and "/decision/intent" not in summary["entities"]
    assert {"/decision/online_hmm2", "/decision/online_switchfunc", "/decision/predicted"} <= set(summary["entities"])
    text = _static(path, recording_view.NOTES_ENTITY, "TextDocument:text")[0]
    assert "robot mode: not recorded" in text and "intent: not recorded" in text
    mode_slot = _views(recording_readback.blueprint_layout(path)["root"])[1]
    assert (mode_slot["view"], mode_slot["origin"]) == ("TextDocument", recording_view.NOTES_ENTITY)
    assert "not recorded" in mode_slot["name"]
    assert "intent not recorded" in _view(path, "/decision")["name"]
    assert json.loads(summary["properties"]["replay"]["not_recorded"]) == {
        "intent": "intent: not recorded (every tick 'unknown')",
        "mode": "robot mode: not recorded (every tick 'unknown')",
    }

    # A trial with everything recorded: no note, the mode plotted, the decision view says "vs intent".
    full = recording.write_recording(tmp_path / "full.rrd", trial, frames, predictions, "4HMMs")
    assert recording_view.NOTES_ENTITY not in recording_readback.read_back_summary(full)["static_entities"]
    assert _view(full, "/mode")["view"] == "TimeSeries" and "vs intent" in _view(full, "/decision")["name"]


def test_an_intent_of_rest_throughout_is_said_too(sim):
    _, frames, _ = sim
    assert recording.not_recorded(frames.with_columns(pl.lit("rest").alias("intent"))) == {"intent": "intent: nothing to plot (only rest)"}
    assert recording.not_recorded(frames) == {}


def test_the_whole_path_is_thinner_and_paler_than_the_trail(tmp_path, sim):
    trial, frames, predictions = sim
    path = recording.write_recording(tmp_path / "t.rrd", trial, frames, predictions, "4HMMs")
    for grip in ("grip_robot", "grip_person"):
        (path_radius,) = _static(path, f"/world/path/{grip}", "LineStrips3D:radii")
        (trail_radius,) = _static(path, f"/world/trail/{grip}", "LineStrips3D:radii")
        # Both in UI points (negative radii): the same on screen whatever the eye's distance.
        assert path_radius < 0 and trail_radius < 0 and abs(path_radius) <= abs(trail_radius) / 2
        (path_colour,) = _static(path, f"/world/path/{grip}", "LineStrips3D:colors")
        (trail_colour,) = _static(path, f"/world/trail/{grip}", "LineStrips3D:colors")
        # Opaque (the viewer does not blend a line's alpha), so paleness must be in the colour itself.
        assert path_colour & 0xFF == 255
        background = recording_view.BACKGROUND_3D
        assert _contrast(_rgb(path_colour), background) - 1 < 0.5 * (_contrast(_rgb(trail_colour), background) - 1)
