"""Typed, frozen views of the workflow configuration.

The YAML is validated against ``workflow/schemas/config.schema.yaml`` when Snakemake starts;
stage code receives these dataclasses (built at the CLI boundary) and never digs in raw dicts.
Rules pass a dataset's section to a verb as JSON (``--dataset-config``), so values given with
``snakemake --config`` reach the code and a change of them reruns the rules that use them.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.core.catalog import SWITCHFUNC_CAMPAIGNS, TICK_MS
from pipeline.core.errors import ConfigError
from pipeline.core.trial import DEFAULT_TOPICS, metadata_problem

AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
FEATURES = AXES + ("x", "y", "yaw")

# Ty corrections of the 2016 robot programs, piecewise in joint 7 (kuka2016 README).
TY_CORRECTIONS = ("none", "running2hmms", "running4hmms")
# Flange frames a recording may use, named by where its x and z axes point. The contract's is
# x towards the person, z up. The 2016 iiwa's tool frame has z down (KUKA C ≈ π) and x back
# towards the robot's base (its lateral pushes give Tz = −L·Fy, the contract's +L·Fy): the
# contract's frame turned by π about y, so x and z components change sign and yaw gains π.
FRAMES = ("x_person_z_up", "x_person_z_down", "x_base_z_down")
FRAME_SIGNS = {
    "x_person_z_up": dict.fromkeys(AXES, 1.0),
    "x_person_z_down": {"fx": 1.0, "fy": -1.0, "fz": -1.0, "tx": 1.0, "ty": -1.0, "tz": -1.0},
    "x_base_z_down": {"fx": -1.0, "fy": 1.0, "fz": -1.0, "tx": -1.0, "ty": 1.0, "tz": -1.0},
}
FRAME_YAW = {"x_person_z_up": 0.0, "x_person_z_down": 0.0, "x_base_z_down": math.pi}


def _get(section: dict, key: str, where: str, kind=None, default=...):
    if key not in section:
        if default is ...:
            raise ConfigError("config", f"{where}.{key}", "required key missing")
        return default
    value = section[key]
    # bool is an int subclass in Python, but `true` is never a valid number here.
    if kind is not None and (not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool)):
        raise ConfigError("config", f"{where}.{key}", f"expected {getattr(kind, '__name__', kind)}, got {value!r}")
    return value


@dataclass(frozen=True)
class Calibration:
    """Offsets added to the raw wrench (N, N·m) and the program's joint-7 Ty correction."""

    offsets: dict[str, float]
    ty_correction: str = "none"
    joint7_name: str = "J7"

    @staticmethod
    def from_dict(d: dict, where: str) -> "Calibration":
        offsets = _get(d, "offsets", where, dict, {})
        unknown = set(offsets) - set(AXES)
        if unknown:
            raise ConfigError("config", f"{where}.offsets", f"expected keys among {list(AXES)}, got {sorted(unknown)}")
        for axis, value in offsets.items():
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise ConfigError("config", f"{where}.offsets.{axis}", f"expected a number, got {value!r}")
        ty = _get(d, "ty_correction", where, str, "none")
        if ty not in TY_CORRECTIONS:
            raise ConfigError("config", f"{where}.ty_correction", f"expected one of {list(TY_CORRECTIONS)}, got {ty!r}")
        return Calibration({a: float(offsets.get(a, 0.0)) for a in AXES}, ty, _get(d, "joint7_name", where, str, "J7"))


# Keys a dataset section may hold (the schema documents each); the workflow-only ones are read by
# the Snakefile (which files to import, which campaigns to segment), not by the stage code.
DATASET_KEYS = frozenset(
    {
        "kind",
        "topics",
        "calibration",
        "max_gap_ms",
        "max_force_n",
        "max_torque_nm",
        "max_position_m",
        "frame",
        "path",
        "sequences",
        "test_sequences",
        "datarecord",
        "training_campaigns",
        "trial_metadata",
        "time_base",
        "annotations",
        "trial_table",
        "study",
        "exclude",
        "test_trials",
    }
)


@dataclass(frozen=True)
class DatasetConfig:
    """One entry of ``datasets:`` as the ingest and importers need it.

    ``max_force_n`` and ``max_torque_nm`` are plausibility limits on the recorded wrench: a sample
    whose force (torque) vector is longer is refused by the ingest, naming the value, the message
    and the limit (a flipped float gives 1e251 N, not a hard push). Defaults 500 N and 100 N·m,
    several times what a person exerts on a co-manipulated board. ``max_position_m`` does the
    same for the pose: a position farther than this from the pose frame's origin is refused
    (default 10 m, many times an arm's reach; raise it for poses in a map frame).
    """

    name: str
    topics: dict[str, str]
    calibration: Calibration
    kind: str = "mcap"  # simulated | mcap | kuka2016 (DATASET_KINDS)
    max_gap_ms: float = 200.0
    max_force_n: float = 500.0
    max_torque_nm: float = 100.0
    max_position_m: float = 10.0
    tick_ms: int = TICK_MS  # the study's tick (pipeline.core.catalog), not a dataset's choice
    frame: str = "x_person_z_up"
    path: str | None = None
    sequences: dict[str, str] = field(default_factory=dict)
    test_sequences: dict[str, str] | None = None
    # The trial metadata of a file that has no "trial" Metadata record (real ROS 2 bags have none):
    # contract keys and values; the trial id is the file's name. None: such a file is refused.
    trial_metadata: dict[str, str] | None = None
    # The time of a stamped message (wrench, pose, joint states): its log_time or its header.stamp.
    time_base: str = "log_time"
    # CSV files (paths from the project root, pipeline/io/recorded.py): intent intervals per trial, and
    # metadata per trial for files without a "trial" record.
    annotations: str | None = None
    trial_table: str | None = None
    # Trial ids left out of the dataset (a damaged recording, a trial to drop): never read.
    exclude: tuple[str, ...] = ()
    # The test split chosen by hand (trial ids), instead of the seeded stratified one; None: seeded.
    test_trials: tuple[str, ...] | None = None

    @staticmethod
    def from_dict(name: str, d: dict) -> "DatasetConfig":
        where = f"datasets.{name}"
        if not isinstance(d, dict):
            raise ConfigError("config", where, f"expected a mapping, got {d!r}")
        unknown = set(d) - DATASET_KEYS
        if unknown:
            raise ConfigError("config", f"{where}.{sorted(unknown)[0]}", f"unknown key (expected one of {sorted(DATASET_KEYS)})")
        kind = dataset_kind(d)
        if kind not in DATASET_KINDS:
            raise ConfigError("config", f"{where}.kind", f"expected one of {list(DATASET_KINDS)}, got {kind!r}")
        topics = _get(d, "topics", where, dict, {})
        unknown = set(topics) - set(DEFAULT_TOPICS)
        if unknown:
            raise ConfigError("config", f"{where}.topics", f"expected roles among {sorted(DEFAULT_TOPICS)}, got {sorted(unknown)}")
        for role, topic in topics.items():
            if not isinstance(topic, str) or not topic.startswith("/"):
                raise ConfigError("config", f"{where}.topics.{role}", f"expected a topic name starting with '/', got {topic!r}")
        max_gap = _get(d, "max_gap_ms", where, (int, float), 200.0)
        if max_gap <= 0:
            raise ConfigError("config", f"{where}.max_gap_ms", f"expected a positive number, got {max_gap!r}")
        limits = {}
        for key, default in (("max_force_n", 500.0), ("max_torque_nm", 100.0), ("max_position_m", 10.0)):
            value = _get(d, key, where, (int, float), default)
            if not math.isfinite(value) or value <= 0:
                raise ConfigError("config", f"{where}.{key}", f"expected a positive finite number, got {value!r}")
            limits[key] = float(value)
        frame = _get(d, "frame", where, str, "x_person_z_up")
        if frame not in FRAMES:
            raise ConfigError("config", f"{where}.frame", f"expected one of {list(FRAMES)}, got {frame!r}")
        test = d.get("test_sequences")
        if test is not None and (not isinstance(test, dict) or set(test) != {"rotation", "translation"}):
            raise ConfigError("config", f"{where}.test_sequences", f"expected {{rotation: <path>, translation: <path>}}, got {test!r}")
        time_base = _get(d, "time_base", where, str, "log_time")
        if time_base not in ("log_time", "header_stamp"):
            raise ConfigError("config", f"{where}.time_base", f"expected log_time or header_stamp, got {time_base!r}")
        trial_metadata = _get(d, "trial_metadata", where, dict, None)
        if trial_metadata is not None:
            if "trial_id" in trial_metadata:
                raise ConfigError("config", f"{where}.trial_metadata.trial_id", "expected no trial_id (each file's trial id is its name)")
            bad = [k for k, v in trial_metadata.items() if not isinstance(k, str) or not isinstance(v, str)]
            if bad:
                raise ConfigError("config", f"{where}.trial_metadata.{bad[0]}", "expected text values (quote numbers)")
            problem = metadata_problem({"trial_id": "t", **trial_metadata})
            if problem is not None:
                raise ConfigError("config", f"{where}.trial_metadata.{problem[0]}", problem[1])
        return DatasetConfig(
            name=name,
            kind=kind,
            topics={**DEFAULT_TOPICS, **topics},
            calibration=Calibration.from_dict(_get(d, "calibration", where, dict, {}), f"{where}.calibration"),
            max_gap_ms=float(max_gap),
            **limits,
            frame=frame,
            path=_get(d, "path", where, str, None),
            sequences=dict(_get(d, "sequences", where, dict, {})),
            test_sequences=dict(test) if test else None,
            trial_metadata=dict(trial_metadata) if trial_metadata is not None else None,
            time_base=time_base,
            annotations=_get(d, "annotations", where, str, None),
            trial_table=_get(d, "trial_table", where, str, None),
            exclude=_trial_ids(d, where, "exclude"),
            test_trials=_trial_ids(d, where, "test_trials") if "test_trials" in d else None,
        )


def _trial_ids(d: dict, where: str, key: str) -> tuple[str, ...]:
    ids = _get(d, key, where, list, [])
    if not all(isinstance(i, str) and i for i in ids) or len(set(ids)) != len(ids):
        raise ConfigError("config", f"{where}.{key}", f"expected distinct trial ids (file or bag folder names), got {ids!r}")
    if key == "test_trials" and not ids:
        raise ConfigError("config", f"{where}.{key}", "expected at least one trial id (leave the key out for the seeded split)")
    if key == "test_trials" and set(ids) & set(d.get("exclude") or ()):
        raise ConfigError("config", f"{where}.{key}", f"names trials that exclude leaves out: {sorted(set(ids) & set(d['exclude']))}")
    return tuple(ids)


@dataclass(frozen=True)
class SegmentConfig:
    """Windowing of frames into labelled sequences (DESIGN.md stage 4)."""

    window: int = 25
    features: tuple[str, ...] = ("ty", "tz", "fx")
    stride: int = 25
    test_fraction: float = 1 / 3
    seed: int = 0

    @staticmethod
    def with_window(d: dict, seed: int, window: int | None) -> "SegmentConfig":
        """The ``segment:`` section at another window length (Table 4's grid), keeping its overlap ratio."""
        if window:
            configured = d.get("window", 25)
            stride = max(1, round(window * d.get("stride", configured) / configured))
            d = {**d, "window": window, "stride": stride}
        return SegmentConfig.from_dict(d, seed)

    @staticmethod
    def from_dict(d: dict, seed: int) -> "SegmentConfig":
        window = _get(d, "window", "segment", int, 25)
        stride = _get(d, "stride", "segment", int, window)
        features = tuple(_get(d, "features", "segment", list, ["ty", "tz", "fx"]))
        fraction = _get(d, "test_fraction", "segment", (int, float), 1 / 3)
        if window < 2 or stride < 1:
            raise ConfigError("config", "segment.window", f"expected window >= 2 and stride >= 1, got {window}, {stride}")
        bad = [f for f in features if f not in FEATURES]
        if bad or not features:
            raise ConfigError("config", "segment.features", f"expected names among {list(FEATURES)}, got {list(features)}")
        if not 0 < fraction < 1:
            raise ConfigError("config", "segment.test_fraction", f"expected a number in (0, 1), got {fraction!r}")
        return SegmentConfig(window, features, stride, float(fraction), seed)


def config_hash(section: object) -> str:
    """Short stable hash of a JSON-able config section (recorded in outputs' metadata)."""
    text = json.dumps(section, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_json_arg(text: str, what: str) -> dict:
    """Parse a JSON config section handed over on the command line."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError("command line", what, f"expected JSON ({exc.msg})") from None
    if not isinstance(value, dict):
        raise ConfigError("command line", what, f"expected a JSON object, got {type(value).__name__}")
    return value


def resolve(path: str, base: Path | None = None) -> Path:
    """A config path relative to the working directory (the project root)."""
    p = Path(path)
    return p if p.is_absolute() or base is None else base / p


def validate_config(config: dict, schema_path: str | Path) -> None:
    """Check ``config`` against the workflow's JSON Schema; raise ConfigError naming the first bad key."""
    import jsonschema
    import yaml

    schema = yaml.safe_load(Path(schema_path).read_text())
    validator = jsonschema.Draft202012Validator(schema)
    error = jsonschema.exceptions.best_match(validator.iter_errors(config))
    if error is not None:
        key = ".".join(str(p) for p in error.absolute_path) or "(top level)"
        raise ConfigError("config", key, error.message)
    simulated_dataset(config)
    for name, section in (config.get("datasets") or {}).items():
        study = section.get("study") if isinstance(section, dict) else None
        if study is not None:
            _check_study(name, study)


# What a dataset is, by its section's ``kind`` (the schema lists each kind's keys):
# - ``simulated``: the built-in default, simulated by the workflow itself (raw/<name>/<campaign>/);
#   exactly one, whose models every closed-loop trial runs with;
# - ``mcap``: recorded MCAP trials or rosbag2 folders dropped in raw/<name>/ (the default kind);
# - ``kuka2016``: the thesis robot's text files, through their importers; the first one present is
#   the reference the simulation is validated and calibrated against.
DATASET_KINDS = ("simulated", "mcap", "kuka2016")


def dataset_kind(section: object) -> str:
    """A dataset section's kind (``mcap`` when it names none)."""
    return section.get("kind", "mcap") if isinstance(section, dict) else "mcap"


def datasets_of_kind(config: dict, kind: str) -> list[str]:
    """The datasets of one kind, in the config's order."""
    return [name for name, section in (config.get("datasets") or {}).items() if dataset_kind(section) == kind]


def simulated_dataset(config: dict) -> str:
    """The name of the config's one simulated dataset."""
    names = datasets_of_kind(config, "simulated")
    if len(names) != 1:
        raise ConfigError("config", "datasets", f"expected exactly one dataset of kind simulated, got {len(names)}")
    return names[0]


def present_kuka2016(config: dict, root: Path | None = None) -> list[str]:
    """The kuka2016 datasets whose folder exists (relative to ``root``), in the config's order."""
    return [name for name in datasets_of_kind(config, "kuka2016") if resolve(config["datasets"][name]["path"], root).is_dir()]


def reference_dataset(config: dict, root: Path | None = None) -> str | None:
    """The first present kuka2016 dataset (:func:`present_kuka2016`), or None."""
    present = present_kuka2016(config, root)
    return present[0] if present else None


def recorded_dataset_names(config: dict) -> list[str]:
    """The recorded MCAP datasets of a workflow config, in its order."""
    return datasets_of_kind(config, "mcap")


def switchfunc_campaigns(recognizers: dict) -> list[str]:
    """The training campaigns SwitchFunc is fitted on: ``switchfunc.campaigns`` of the ``recognizers:``
    section, by default the rotation- and translation-mode ones (thesis section 4.4)."""
    return recognizers.get("switchfunc", {}).get("campaigns", list(SWITCHFUNC_CAMPAIGNS))


def _check_study(name: str, study: dict) -> None:
    """What the schema cannot say: the methods are registered ones (pipeline.core.catalog.METHODS), and a
    method replayed with the dataset's own models can be trained on it, from a grid it lists."""
    from pipeline.core.catalog import METHODS, OWN_TRAINABLE

    grids = set(study.get("grids", []))
    for key, allowed in (("own_methods", OWN_TRAINABLE), ("sim_methods", tuple(METHODS))):
        for i, method in enumerate(study.get(key, [])):
            if method not in allowed:
                raise ConfigError("config", f"datasets.{name}.study.{key}.{i}", f"{method!r} is not one of {list(allowed)}")
    for method in study.get("own_methods", []):
        grid = METHODS[method].grid
        if grid is not None and grid not in grids:
            raise ConfigError(
                "config", f"datasets.{name}.study.own_methods", f"{method} needs its models from grid {grid}: add {grid} to study.grids"
            )
    if not study.get("own_methods") and not study.get("sim_methods") and not grids:
        raise ConfigError("config", f"datasets.{name}.study", "expected grids, own_methods or sim_methods")
