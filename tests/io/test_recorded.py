"""Recorded datasets by configuration alone: rosbag2 folders written by rosbags (an
independent writer), annotation CSVs of intent intervals and per-trial metadata tables."""

from __future__ import annotations

import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import polars as pl
import pytest
import yaml

from conftest import ROOT, copy_project
from pipeline.cli import main
from pipeline.core.config import DatasetConfig
from pipeline.core.errors import TrialFormatError
from pipeline.io.ingest import ingest
from pipeline.io.recorded import discover_trials, read_annotations, read_trial_table

MS = 1_000_000
T0 = 1_700_000_000_000_000_000
TOPICS = {"wrench": "/ft_sensor/wrench", "pose": "/iiwa/ee_pose", "mode": "/experiment/mode"}


def write_bag(
    folder: Path, seconds: float = 8.0, force_x: float = 0.0, late: bool = True, mode: str = "translation", wrench_of=None
) -> None:
    """A rosbag2 folder (metadata.yaml + one MCAP storage file) as a lab's robot would record it:
    other topic names, extra topics (/tf, /rosout), a String mode topic, Unix-epoch times, the
    wrench logged a few ms after its header stamp, some wrench messages written late, no 'trial' record.
    ``wrench_of(i)``: the raw (fx, fy, fz, tx, ty, tz) of sample i (100 Hz; default a slow ramp on fx)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    ty = store.types
    header, time = ty["std_msgs/msg/Header"], ty["builtin_interfaces/msg/Time"]
    vector, quaternion = ty["geometry_msgs/msg/Vector3"], ty["geometry_msgs/msg/Quaternion"]
    n = int(seconds * 100)

    def h(t: int, frame: str):
        return header(stamp=time(sec=t // 10**9, nanosec=t % 10**9), frame_id=frame)

    def cdr(msg) -> bytes:
        return store.serialize_cdr(msg, msg.__msgtype__)

    wrench_msgs = []
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = {
            name: writer.add_connection(topic, msgtype, typestore=store)
            for name, topic, msgtype in (
                ("wrench", TOPICS["wrench"], "geometry_msgs/msg/WrenchStamped"),
                ("pose", TOPICS["pose"], "geometry_msgs/msg/PoseStamped"),
                ("mode", TOPICS["mode"], "std_msgs/msg/String"),
                ("tf", "/tf", "tf2_msgs/msg/TFMessage"),
                ("rosout", "/rosout", "rcl_interfaces/msg/Log"),
            )
        }
        writer.write(conn["mode"], T0, cdr(ty["std_msgs/msg/String"](data=mode)))
        for i in range(n):
            t = T0 + i * 10 * MS
            fx, fy, fz, tx, ty_, tz = wrench_of(i) if wrench_of else (force_x + 0.01 * i, 1.0, 0.0, 0.0, 0.2, -0.1)
            wrench = ty["geometry_msgs/msg/WrenchStamped"](
                header=h(t, "ft"), wrench=ty["geometry_msgs/msg/Wrench"](force=vector(x=fx, y=fy, z=fz), torque=vector(x=tx, y=ty_, z=tz))
            )
            wrench_msgs.append((t + 4 * MS, cdr(wrench)))
            pose = ty["geometry_msgs/msg/PoseStamped"](
                header=h(t, "base"),
                pose=ty["geometry_msgs/msg/Pose"](
                    position=ty["geometry_msgs/msg/Point"](x=0.0, y=0.0005 * i, z=0.6), orientation=quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
                ),
            )
            writer.write(conn["pose"], t, cdr(pose))
            if i % 10 == 0:
                tf = ty["geometry_msgs/msg/TransformStamped"](
                    header=h(t, "base"),
                    child_frame_id="flange",
                    transform=ty["geometry_msgs/msg/Transform"](
                        translation=vector(x=0.0, y=0.0, z=0.6), rotation=quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
                    ),
                )
                writer.write(conn["tf"], t, cdr(ty["tf2_msgs/msg/TFMessage"](transforms=[tf])))
        order = list(range(n))
        if late:  # messages 100-119 written after the rest: log time goes back in file order
            order = order[:100] + order[120:] + order[100:120]
        for i in order:
            writer.write(conn["wrench"], *wrench_msgs[i])
        log = ty["rcl_interfaces/msg/Log"](
            stamp=time(sec=T0 // 10**9, nanosec=0), level=20, name="logger", msg="done", file="x.cpp", function="f", line=1
        )
        writer.write(conn["rosout"], T0 + n * 10 * MS, cdr(log))


def bags_config(tmp: Path, **extra) -> dict:
    return {
        "topics": TOPICS,
        "max_gap_ms": 200,
        "time_base": "header_stamp",
        "trial_metadata": {"task": "TRANSLATION", "condition": "translation"},
        **extra,
    }


def test_rosbag2_folders_annotations_and_trial_table_by_config_alone(tmp_path):
    raw = tmp_path / "raw" / "bags"
    for name, fx in (("session_a", 0.0), ("session_b", 5.0)):
        write_bag(raw / name, force_x=fx)
    (tmp_path / "annotations.csv").write_text(
        "trial,start_s,end_s,intent\nsession_a,0,1,rest\nsession_a,1,6,translation\nsession_a,6,8,rest\nsession_b,2,5,rotation\n"
    )
    (tmp_path / "trials.csv").write_text("trial,subject,hand\nsession_a,p01,right\nsession_b,p02,left\n")
    found = discover_trials(raw)
    assert [p.parent.name for p in found] == ["session_a", "session_b"]
    cfg = DatasetConfig.from_dict(
        "bags", bags_config(tmp_path, annotations=str(tmp_path / "annotations.csv"), trial_table=str(tmp_path / "trials.csv"))
    )
    frames = ingest(found, cfg)
    a = frames.filter(pl.col("trial_id") == "session_a")
    b = frames.filter(pl.col("trial_id") == "session_b")
    assert a.height == 200 and b.height == 200  # 8 s at 25 Hz, by the stamps (0 … 7.99 s)
    t = a["t_s"].to_numpy()
    intent = a["intent"].cast(pl.String).to_numpy()
    assert (intent[(t >= 1) & (t < 6)] == "translation").all() and (intent[(t < 1) | (t >= 6)] == "rest").all()
    tb, ib = b["t_s"].to_numpy(), b["intent"].cast(pl.String).to_numpy()
    assert (ib[(tb >= 2) & (tb < 5)] == "rotation").all() and (ib[(tb < 2) | (tb >= 5)] == "unknown").all()
    assert a["subject"][0] == "p01" and b["subject"][0] == "p02" and b["hand"][0] == "left"
    assert a["task"][0] == "TRANSLATION" and a["meta_metadata_from"][0] == "config"
    assert a["meta_intent_from"][0] == "annotations"
    assert (a["mode"].cast(pl.String) == "translation").all()  # the String mode topic, renamed by config
    # the late-written wrench messages are read in time order: fx rises by 0.04 N per tick
    np.testing.assert_allclose(np.diff(a["fx"].to_numpy()), 0.04, atol=1e-9)


def test_a_rosbag2_dataset_goes_to_sequences_through_snakemake(tmp_path):
    work = tmp_path / "project"
    work.mkdir()
    shutil.copy(ROOT / "Snakefile", work)
    shutil.copytree(ROOT / "workflow", work / "workflow")
    for name in ("session_a", "session_b", "session_c"):
        write_bag(work / "raw" / "bags" / name)
    (work / "annotations.csv").write_text(
        "trial,start_s,end_s,intent\n"
        + "".join(f"{s},1,4,translation\n{s},4,7,rotation\n" for s in ("session_a", "session_b", "session_c"))
    )
    config = {"datasets": {"bags": {**bags_config(work), "annotations": "annotations.csv"}}}
    (work / "bags.yaml").write_text(yaml.safe_dump(config))
    run = subprocess.run(
        [sys.executable, "-m", "snakemake", "processed/bags/sequences.parquet", "--cores", "1", "--configfile", "bags.yaml"],
        cwd=work,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    seq = pl.read_parquet(work / "processed/bags/sequences.parquet")
    assert set(seq["trial_id"]) == {"session_a", "session_b", "session_c"}
    assert set(seq["intent"].cast(pl.String)) == {"rotation", "translation"}
    # Changing the annotations reruns the ingest.
    (work / "annotations.csv").write_text("trial,start_s,end_s,intent\nsession_a,1,7,translation\n")
    dry = subprocess.run(
        [sys.executable, "-m", "snakemake", "processed/bags/sequences.parquet", "-n", "--cores", "1", "--configfile", "bags.yaml"],
        cwd=work,
        capture_output=True,
        text=True,
    )
    assert "ingest_recorded" in dry.stdout + dry.stderr


def _labelled_bags(work: Path, dataset: str, n: int = 6) -> None:
    """``n`` bags in ``raw/<dataset>/``, alternately held in rotation and translation mode, each a translation
    then a rotation (``annotations.csv``, ``trials.csv`` with each bag's condition, at the project root),
    whose forces differ by intent as a person's would (translating: a sideways push and a pull; turning: a
    torque)."""
    rng = np.random.default_rng(14)
    rows = ["trial,condition"]
    for k in range(n):
        name, mode = f"session_{k}", ("rotation", "translation")[k % 2]
        noise = rng.normal(0.0, 0.3, (800, 6)).cumsum(axis=0) * 0.1  # a smooth wander

        def wrench_of(i, noise=noise):
            t = i / 100
            if 1.0 <= t < 4.0:  # translating: a sideways push with a pull along the board
                base = (3.6 + 3.0, -3.0 + 9.0, 0.0, 0.0, -1.0, 2.0 + np.sin(6 * t))
            elif 4.0 <= t < 7.0:  # turning: a torque, a slight push towards the grip
                base = (3.6 - 1.0, -3.0 + 2.0, 0.0, 0.0, 0.2, 5.0 + np.sin(6 * t))
            else:
                base = (3.6, -3.0, 0.0, 0.0, 0.0, 0.0)
            return tuple(float(b + e) for b, e in zip(base, noise[i]))

        write_bag(work / "raw" / dataset / name, mode=mode, wrench_of=wrench_of)
        rows.append(f"{name},{mode}")
    (work / "trials.csv").write_text("\n".join(rows) + "\n")
    (work / "annotations.csv").write_text(
        "trial,start_s,end_s,intent\n" + "".join(f"session_{k},1,4,translation\nsession_{k},4,7,rotation\n" for k in range(n))
    )


def test_the_example_config_and_the_readmes_command_run_as_printed(tmp_path):
    """workflow/configs/my_bags.example.yaml copied as the README says, bags where it says, and the README's
    step-5 command run word for word: the dataset's sequences, both splits; the whole run plans its study."""
    work = copy_project(tmp_path / "project")
    shutil.copy(work / "workflow/configs/my_bags.example.yaml", work / "my_bags.yaml")
    example = (work / "my_bags.yaml").read_text(encoding="utf-8")
    schema = yaml.safe_load((ROOT / "workflow/schemas/config.schema.yaml").read_text())
    for key in schema["$defs"]["mcap_dataset"]["properties"]:  # every key a recorded dataset takes, shown
        assert re.search(rf"^\s*#?\s*{key}:", example, re.M), key
    _labelled_bags(work, "mybags")
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    step = re.search(r"^5\. `(snakemake [^`]+)`", readme, re.M)
    assert step, "the README's step 5 is a command in backquotes"
    command = step.group(1).replace("<name>", "mybags")
    assert command == "snakemake processed/mybags/sequences.parquet --cores all --configfile my_bags.yaml"
    result = subprocess.run([sys.executable, "-m", *shlex.split(command)], cwd=work, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-3000:]
    sequences = pl.read_parquet(work / "processed/mybags/sequences.parquet")
    assert set(sequences["split"]) == {"train", "test"} and set(sequences["trial_id"]) == {f"session_{k}" for k in range(6)}
    frames = pl.read_parquet(work / "processed/mybags/frames.parquet")
    assert set(frames["meta_intent_from"]) == {"annotations"}  # the labels came from the CSV the example names
    plan = subprocess.run(
        [sys.executable, "-m", "snakemake", "--dry-run", "--configfile", "my_bags.yaml"], cwd=work, capture_output=True, text=True
    )
    assert plan.returncode == 0, plan.stderr[-3000:]
    assert "reports/tables/table_replay_accuracy_own_mybags.md" in plan.stdout + plan.stderr


def test_a_labelled_rosbag2_dataset_goes_through_the_whole_study(tmp_path):
    """Six bags, three held in rotation mode and three in translation mode, each a translation then a
    rotation (annotation CSV), whose forces differ by intent as a person's would (translating: a
    sideways push and a pull; turning: a torque): its own grids (Tables 8 and 12), SwitchFunc fitted
    on its train trials, and every method replayed over its test trials against the labels, with its
    own models and the simulation's; the tables name the dataset."""
    work = copy_project(tmp_path / "project")
    shutil.copy(ROOT / "tests" / "config_small.yaml", work / "small.yaml")
    _labelled_bags(work, "bags")
    # the example config's section, edited as a user would: their task, their sensor's offsets
    example = yaml.safe_load((ROOT / "workflow/configs/my_bags.example.yaml").read_text())["datasets"]["mybags"]
    bags = {
        **example,
        "trial_metadata": {**example["trial_metadata"], "task": "COMBINED"},
        "calibration": {**example["calibration"], "offsets": {**example["calibration"]["offsets"], "fx": -3.6, "fy": 3.0}},
    }
    assert bags["study"] == {
        "grids": [8, 12],
        "own_methods": ["2HMMs_RotTra", "4HMMs", "SwitchFunc"],
        "sim_methods": ["2HMMs_RotTra", "SwitchFunc"],
    }
    (work / "bags.yaml").write_text(yaml.safe_dump({"datasets": {"bags": bags}}))
    targets = [
        f"reports/tables/table_{t}_{s}_bags.md"
        for t in ("replay_accuracy", "replay_switches", "replay_tests", "replay_latency")
        for s in ("own", "sim")
    ]
    targets += [
        "reports/tables/table_08_rottra_states_bags.md",
        "reports/tables/table_12_4hmms_states_bags.md",
        "reports/rerun/bags/own",
        "reports/rerun/bags/sim",
    ]
    run = subprocess.run(
        [sys.executable, "-m", "snakemake", *targets, "--cores", "2", "--configfile", "small.yaml", "bags.yaml"],
        cwd=work,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    sequences = pl.read_parquet(work / "processed/bags/sequences.parquet")
    test_trials = set(sequences.filter(pl.col("split") == "test")["trial_id"])
    assert test_trials and len(test_trials) < 6
    for source, methods in (("own", {"2HMMs_RotTra", "4HMMs", "SwitchFunc"}), ("sim", {"2HMMs_RotTra", "SwitchFunc"})):
        metrics = pl.read_parquet(work / f"processed/bags/eval/{source}/metrics.parquet")
        assert set(metrics["method"]) == methods
        assert set(metrics["trial_id"]) == test_trials  # the trials its own models never saw
        table = (work / f"reports/tables/table_replay_accuracy_{source}_bags.md").read_text()
        assert "bags" in table and "COMBINED" in table
        # recorded trials in their own words: no simulated person, no simulator's cap, no "the 1 tasks"
        for kind in ("accuracy", "switches", "tests", "latency"):
            text = (work / f"reports/tables/table_replay_{kind}_{source}_bags.md").read_text()
            for words in ("simulated person", "gave up", "simulator", "the 1 tasks"):
                assert words not in text, (kind, words)
    own = pl.read_parquet(work / "processed/bags/eval/own/metrics.parquet")
    # forces that differ this much by intent: the dataset's own 2-HMM pair gets most ticks right
    assert own.filter(pl.col("method") == "2HMMs_RotTra")["accuracy"].mean() > 0.8
    # the report's section for the dataset: its grids and its replay tables, no thesis values beside them
    config = yaml.safe_load((ROOT / "workflow" / "config.yaml").read_text())
    config["datasets"]["bags"] = bags
    report = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline",
            "report",
            "--output",
            "reports/report.html",
            "--tables-dir",
            "reports/tables",
            "--figures-dir",
            "reports/figures",
            "--rerun-dir",
            "reports/rerun",
            "--config-json",
            json.dumps(config),
        ],
        cwd=work,
        capture_output=True,
        text=True,
    )
    assert report.returncode == 0, report.stderr[-3000:]
    page = (work / "reports/report.html").read_text()
    section = page[page.index('<h2 id="recorded">') : page.index('<h2 id="validation">')]
    for stem in (
        "table_08_rottra_states_bags",
        "table_12_4hmms_states_bags",
        "table_replay_accuracy_own_bags",
        "table_replay_tests_sim_bags",
    ):
        assert f'id="{stem}"' in section, stem
    assert "thesis' published values" not in section
    switchfunc = json.loads((work / "processed/bags/models/SwitchFunc/params.json").read_text())
    assert switchfunc["n_ticks"] > 0
    # Rerun recordings of the test trials, one folder per method, read through the bags' own topic names
    for source, methods in (("own", ("2HMMs_RotTra", "4HMMs", "SwitchFunc")), ("sim", ("2HMMs_RotTra", "SwitchFunc"))):
        for method in methods:
            assert sorted(p.stem for p in (work / f"reports/rerun/bags/{source}/{method}").glob("*.rrd")) == sorted(test_trials)


@pytest.mark.parametrize(
    "text, message",
    [
        ("trial,start_s,end_s\nx,0,1\n", "line 1: expected columns ['trial', 'start_s', 'end_s', 'intent']"),
        ("trial,start_s,end_s,intent\nx,0,1,jump\n", "line 2, column intent: expected one of"),
        ("trial,start_s,end_s,intent\nx,2,1,rest\n", "line 2: expected start_s < end_s"),
        ("trial,start_s,end_s,intent\nx,0,nan,rest\n", "line 2, column end_s: expected finite seconds"),
        ("trial,start_s,end_s,intent\nx,0,one,rest\n", "line 2, column end_s: expected seconds, got 'one'"),
        ("trial,start_s,end_s,intent\nx,0,2,rest\nx,1,3,rotation\n", "line 3: trial 'x': interval 1.0-3.0 s overlaps"),
        ("trial,start_s,end_s,intent\nx,0,2,rest,extra\n", "line 2: expected 4 cells"),
        ("trial,start_s,end_s,intent,note\nx,0,2,rest,a\n", "line 1: expected the columns"),
    ],
)
def test_annotation_csv_refusals_name_the_line(tmp_path, text, message):
    path = tmp_path / "a.csv"
    path.write_text(text)
    with pytest.raises(TrialFormatError, match=message.replace("(", r"\(").replace("[", r"\[").replace(".", r"\.")):
        read_annotations(path)


def test_trial_table_refusals(tmp_path):
    path = tmp_path / "t.csv"
    for text, message in (
        ("trial,task\nx,JUMP\n", "line 2, column task: expected one of"),
        ("trial,subject\nx,a\nx,b\n", "line 3, column trial: expected one row per trial"),
        ("trial,trial_id\nx,y\n", "no trial_id column"),
        ("name,task\nx,ROTATION\n", "line 1: expected columns ['trial']"),
    ):
        path.write_text(text)
        with pytest.raises(TrialFormatError, match=message.replace("[", r"\[")):
            read_trial_table(path)


def test_csvs_must_name_the_dataset_s_trials_and_bags_one_storage_file(tmp_path, capsys):
    raw = tmp_path / "raw"
    write_bag(raw / "session_a", seconds=3.0, late=False)
    (tmp_path / "a.csv").write_text("trial,start_s,end_s,intent\nsesion_a,0,1,rest\n")  # misspelt
    cfg = DatasetConfig.from_dict("bags", bags_config(tmp_path, annotations=str(tmp_path / "a.csv")))
    with pytest.raises(
        TrialFormatError,
        match=r"a.csv: line 2, column trial: names trials that are not in the dataset: "
        r"\['sesion_a'\]",
    ):
        ingest(discover_trials(raw), cfg)
    # through the CLI: one line, exit 2, nothing written
    out = tmp_path / "frames.parquet"
    args = [
        "ingest",
        "--dataset",
        "bags",
        "--dataset-config",
        __import__("json").dumps(bags_config(tmp_path, annotations=str(tmp_path / "a.csv"))),
        "--input-dir",
        str(raw),
        "--output",
        str(out),
    ]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len([line for line in err if line.startswith("error:")]) == 1 and "sesion_a" in err[-1]
    assert not out.exists()
    # a bag split over two storage files is refused by name
    meta = raw / "session_a" / "metadata.yaml"
    info = yaml.safe_load(meta.read_text())
    info["rosbag2_bagfile_information"]["relative_file_paths"].append("session_a_1.mcap")
    meta.write_text(yaml.safe_dump(info))
    with pytest.raises(TrialFormatError, match="relative_file_paths: expected one storage file per bag"):
        discover_trials(raw)


def test_a_table_row_for_a_file_with_its_own_record_is_refused(tmp_path):
    from conftest import make_trial
    from pipeline.io.mcap_writer import write_trial

    t = np.arange(0, 2000, 10) * MS
    write_trial(tmp_path / "t001.mcap", make_trial(t, trial_id="t001"))
    (tmp_path / "trials.csv").write_text("trial,subject\nt001,p09\n")
    cfg = DatasetConfig.from_dict("rec", {"trial_table": str(tmp_path / "trials.csv")})
    with pytest.raises(TrialFormatError, match="has its own 'trial' Metadata record"):
        ingest([tmp_path / "t001.mcap"], cfg)


@pytest.mark.parametrize(
    "study, key, message",
    [
        ({"grids": [8], "own_methods": ["4HMMs"]}, "datasets.bags.study.own_methods", "4HMMs needs its models from grid 12"),
        ({}, "datasets.bags.study", "expected grids, own_methods or sim_methods"),
        ({"grids": [4]}, "datasets.bags.study.grids.0", "4 is not one of"),
        ({"own_methods": ["2HMMs_OnlyImp"]}, "datasets.bags.study.own_methods.0", "is not one of"),
    ],
)
def test_a_study_that_cannot_run_is_refused_by_key(study, key, message):
    from pipeline.core.config import validate_config
    from pipeline.core.errors import ConfigError

    config = yaml.safe_load((ROOT / "workflow" / "config.yaml").read_text())
    config["datasets"]["bags"] = {**bags_config(Path(".")), "study": study}
    with pytest.raises(ConfigError, match=message) as caught:
        validate_config(config, ROOT / "workflow" / "schemas" / "config.schema.yaml")
    assert key in str(caught.value)


@pytest.mark.parametrize(
    "change, key, message",
    [
        (lambda d: d.update(second={**d["sim"]}), "datasets", "expected exactly one dataset of kind simulated, got 2"),
        (lambda d: d.pop("sim"), "datasets", "expected exactly one dataset of kind simulated, got 0"),
        (lambda d: d["kuka2016"].pop("path"), "datasets.kuka2016", "'path' is a required property"),
        (lambda d: d.update(bags={"kind": "rosbag"}), "datasets.bags.kind", "'mcap' was expected"),
        # A section that names no kind is a recorded MCAP dataset: the simulated dataset's keys are refused there.
        (lambda d: d.update(bags={"training_campaigns": ["train_rotation"]}), "datasets.bags", "'training_campaigns' was unexpected"),
    ],
)
def test_dataset_kinds_are_checked_by_key(change, key, message):
    from pipeline.core.config import validate_config
    from pipeline.core.errors import ConfigError

    config = yaml.safe_load((ROOT / "workflow" / "config.yaml").read_text())
    change(config["datasets"])
    with pytest.raises(ConfigError, match=message) as caught:
        validate_config(config, ROOT / "workflow" / "schemas" / "config.schema.yaml")
    assert f"config: {key}:" in str(caught.value)


def test_datasets_by_kind():
    from pipeline.core.config import DatasetConfig, datasets_of_kind, recorded_dataset_names, simulated_dataset

    config = {"datasets": {"lab": {"kind": "simulated"}, "bags": {}, "robot": {"kind": "kuka2016"}, "more": {"kind": "mcap"}}}
    assert simulated_dataset(config) == "lab"
    assert recorded_dataset_names(config) == ["bags", "more"]
    assert datasets_of_kind(config, "kuka2016") == ["robot"]
    assert DatasetConfig.from_dict("bags", {}).kind == "mcap"
    assert DatasetConfig.from_dict("robot", {"kind": "kuka2016"}).kind == "kuka2016"


def test_a_short_or_long_csv_row_says_how_many_cells_it_has(tmp_path):
    path = tmp_path / "a.csv"
    path.write_text("trial,start_s,end_s,intent\nsession_a,0,1\n")
    with pytest.raises(TrialFormatError, match="line 2: expected 4 cells, got 3"):
        read_annotations(path)
    path.write_text("trial,start_s,end_s,intent\nsession_a,0,1,rest,extra,more\n")
    with pytest.raises(TrialFormatError, match="line 2: expected 4 cells, got 6"):
        read_annotations(path)


def test_inspect_takes_a_rosbag2_folder_and_the_verbs_explain_their_arguments(tmp_path, capsys):
    write_bag(tmp_path / "session_a", seconds=3.0, late=False)
    assert main(["inspect", str(tmp_path / "session_a")]) == 0
    assert '"topics"' in capsys.readouterr().out
    for verb, text in (("ingest", "the frames.parquet to write"), ("inspect", "a rosbag2 folder")):
        with pytest.raises(SystemExit):
            main([verb, "--help"])
        assert text in capsys.readouterr().out


def _bags_of(work: Path, dataset: str, spans: dict[str, tuple[str, list[tuple[float, float, str]]]]) -> dict:
    """Bags ``name → (robot mode, annotation intervals)``, their annotation CSV at the project root, and the
    dataset's config section."""
    rows = []
    for name, (mode, intervals) in spans.items():
        write_bag(work / "raw" / dataset / name, mode=mode)
        rows += [f"{name},{a},{b},{intent}\n" for a, b, intent in intervals]
    (work / f"{dataset}.csv").write_text("trial,start_s,end_s,intent\n" + "".join(rows))
    return {**bags_config(work), "annotations": f"{dataset}.csv"}


BOTH = [(1, 4, "translation"), (4, 7, "rotation")]


def test_too_few_trials_are_refused_before_any_job_with_the_counts_and_what_to_do(tmp_path):
    """One bag per robot mode, each with both intents: the seeded split puts a stratum of one trial in train,
    so Table 8 has no test windows and no replay has a trial. A dry run refuses it, before any job, with the
    trials per mode and intent in each split and the ways out; the test trials chosen by hand let it run."""
    work = copy_project(tmp_path / "project")
    section = _bags_of(work, "few", {"one": ("rotation", BOTH), "two": ("translation", BOTH)})
    study = {"grids": [8], "own_methods": ["2HMMs_RotTra", "SwitchFunc"], "sim_methods": ["SwitchFunc"]}
    (work / "few.yaml").write_text(yaml.safe_dump({"datasets": {"few": {**section, "study": study}}}))
    plan = subprocess.run(
        [sys.executable, "-m", "snakemake", "--dry-run", "--configfile", "few.yaml"], cwd=work, capture_output=True, text=True
    )
    assert plan.returncode != 0
    assert (
        "error: datasets.few: too few trials for its study: study.grids 8 (2HMMs_RotTra) needs test-split windows "
        "of both intents in robot mode rotation or translation; replaying study.own_methods and study.sim_methods "
        "needs trials in the test split, there are none"
    ) in plan.stderr, plan.stderr[-3000:]
    assert (
        "mode rotation × intent rotation 1/0; mode rotation × intent translation 1/0; mode translation × intent "
        "rotation 1/0; mode translation × intent translation 1/0"
    ) in plan.stderr
    assert "datasets.few.test_trials: [trial ids]" in plan.stderr and "two trials at least" in plan.stderr
    assert not (work / "processed").exists() or not any((work / "processed").rglob("*.json"))  # no job ran
    # the test split chosen by hand: "one" tests, "two" trains; Table 8 then has windows of both intents in both
    (work / "few.yaml").write_text(yaml.safe_dump({"datasets": {"few": {**section, "study": study, "test_trials": ["one"]}}}))
    run = subprocess.run(
        [sys.executable, "-m", "snakemake", "processed/few/sequences.parquet", "--cores", "1", "--configfile", "few.yaml"],
        cwd=work,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert "few: 2 trials with windows, 1 in the test split (chosen by hand, test_trials)" in run.stderr
    sequences = pl.read_parquet(work / "processed/few/sequences.parquet")
    assert dict(sequences.select("trial_id", "split").unique().iter_rows()) == {"one": "test", "two": "train"}
    from pipeline.io.sequences import read_sequences

    assert read_sequences(work / "processed/few/sequences.parquet").split_note.startswith("test trials chosen by hand")


def test_a_dataset_whose_mode_is_its_intent_is_told_what_it_can_train(tmp_path, monkeypatch):
    """Closed-loop recordings: the robot's mode always the intent. No mode has both intents, so neither grid can
    train; the error says so and names what the dataset can still do."""
    from pipeline.core.config import SegmentConfig
    from pipeline.io.datasize import census_at_start

    monkeypatch.chdir(tmp_path)  # the CSV paths are from the project root
    spans = {f"s{k}": (mode, [(1, 7, mode)]) for k, mode in enumerate(["rotation", "translation"] * 3)}
    section = {**_bags_of(tmp_path, "loop", spans), "study": {"grids": [12], "sim_methods": ["4HMMs"]}}
    lines, problems = census_at_start("loop", section, SegmentConfig(), raw_root=tmp_path / "raw", cache_dir=None)
    assert problems == [
        f"study.grids 12 (4HMMs) needs {split}-split windows of both intents in robot mode rotation and in translation"
        for split in ("train", "test")
    ]
    text = "\n".join(lines)
    assert "6 trials with windows, 2 in the test split (seeded" in text
    assert "mode rotation × intent rotation 2/1; mode rotation × intent translation 0/0" in text
    assert "no robot mode holds windows of both intents" in text and "study.sim_methods: [2HMMs_RotTra, 4HMMs, SwitchFunc]" in text
    # a study that only replays the simulation's models runs on it
    replay_only = {**section, "study": {"sim_methods": ["4HMMs"]}}
    assert census_at_start("loop", replay_only, SegmentConfig(), raw_root=tmp_path / "raw", cache_dir=None)[1] == []


def test_the_census_is_counted_once_per_dataset_state_and_a_hand_split_is_checked(tmp_path, monkeypatch):
    from pipeline.core.config import SegmentConfig
    from pipeline.io.datasize import census_at_start
    from pipeline.core.errors import ConfigError

    monkeypatch.chdir(tmp_path)
    section = _bags_of(tmp_path, "c", {"a": ("rotation", BOTH), "b": ("rotation", BOTH), "c": ("rotation", BOTH)})
    where = {"raw_root": tmp_path / "raw", "cache_dir": tmp_path / "cache"}
    lines, problems = census_at_start("c", section, SegmentConfig(), **where)
    assert problems == [] and "mode rotation × intent rotation 2/1; mode rotation × intent translation 2/1" in lines[1]
    cached = json.loads((tmp_path / "cache/c.json").read_text())
    assert cached["format"] == "pipeline.census/1" and len(cached["counts"]) == 6
    (tmp_path / "cache/c.json").write_text(json.dumps({**cached, "counts": [["a", "rotation", "rotation", 1]]}))
    assert "1 trials with windows" in census_at_start("c", section, SegmentConfig(), **where)[0][0]  # read from the cache
    # the labels changed: counted again
    (tmp_path / "c.csv").write_text("trial,start_s,end_s,intent\n" + "".join(f"{t},1,7,rotation\n" for t in "abc"))
    lines = census_at_start("c", section, SegmentConfig(), **where)[0]
    assert "3 trials with windows" in lines[0] and "mode rotation × intent translation 0/0" in lines[1]
    # no study, no test trial: said, not refused
    (tmp_path / "c.csv").write_text("trial,start_s,end_s,intent\na,1,4,translation\na,4,7,rotation\n")
    lines, problems = census_at_start("c", {**section, "exclude": ["b", "c"]}, SegmentConfig(), **where)
    assert problems == [] and "note: no trial is in the test split" in lines[-1]
    with pytest.raises(TrialFormatError, match=r"test_trials: names trials that have no windows: \['z'\]"):
        census_at_start("c", {**section, "test_trials": ["z"]}, SegmentConfig(), **where)
    with pytest.raises(ConfigError, match="test_trials: names trials that exclude leaves out"):
        DatasetConfig.from_dict("c", {**section, "test_trials": ["a"], "exclude": ["a"]})


def test_the_recording_stage_reads_a_bag_as_the_ingest_did(tmp_path, monkeypatch, caplog):
    """The same metadata sources (trial_metadata under the trial-table row), topics and time base: the
    recording stage's log line on where a bag's metadata came from is the ingest's, word for word."""
    from pipeline.report import recording
    from pipeline.core.fileio import write_parquet

    monkeypatch.chdir(tmp_path)
    section = _bags_of(tmp_path, "r", {"s0": ("rotation", BOTH)})
    (tmp_path / "trials.csv").write_text("trial,subject\ns0,p07\n")
    cfg = DatasetConfig.from_dict("r", {**section, "trial_table": "trials.csv"})
    paths = discover_trials(tmp_path / "raw/r")

    def metadata_lines() -> list[str]:
        lines = [r.getMessage() for r in caplog.records if "Metadata record" in r.getMessage()]
        caplog.clear()
        return lines

    with caplog.at_level("WARNING"):
        frames = ingest(paths, cfg)
        from_ingest = metadata_lines()
        write_parquet(frames, tmp_path / "frames.parquet", {"contract": "frames"})
        recording.run(paths, tmp_path / "frames.parquet", None, tmp_path / "rrd", None, cfg)
        from_recording = metadata_lines()
    assert from_ingest == from_recording and len(from_ingest) == 1
    assert "condition='translation', subject='p07', task='TRANSLATION'" in from_ingest[0]
