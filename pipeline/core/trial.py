"""In-memory form of one trial, as the MCAP trial contract (DESIGN.md) carries it.

Times are integer nanoseconds (``int64``) on the trial's clock, as on the MCAP wire.
Every array is validated on construction so that nothing malformed reaches a writer.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

# Role -> default topic. A dataset's config may rename any of them (a real robot's bag).
DEFAULT_TOPICS: dict[str, str] = {
    "wrench": "/robot/wrench",
    "pose": "/robot/pose",
    "mode": "/robot/mode",
    "intent": "/intent/truth",
    "predicted": "/intent/predicted",
    "human_wrench": "/human/wrench",
    "object_pose": "/object/pose",
    "joints": "/robot/joint_states",
}

MODES = ("impedance", "rotation", "translation")
INTENTS = ("rotation", "translation", "rest")
# The two intents a recognizer tells apart: every window, model pair and accuracy is over these.
LABELLED_INTENTS = ("rotation", "translation")
# A recognizer's decision recorded online (/intent/predicted[/<name>]): the admittance mode it put the robot in.
PREDICTIONS = MODES

# Keys every trial's `trial` metadata record carries (DESIGN.md); values are strings.
METADATA_KEYS = (
    "dataset",
    "trial_id",
    "task",
    "condition",
    "subject",
    "hand",
    "direction",
    "speed",
    "seed",
    "config_hash",
    "software_version",
)

# What each contract key may hold: one of the listed values, or text matching the pattern. Every key
# but trial_id may be absent or "" (not recorded); trial_id is required. "free" is a task without a
# protocol (the kuka2016 log); "unknown" a value the recording does not know.
TASKS = ("ROTATION", "TRANSLATION", "COMBINED", "free")
CONDITIONS = MODES + ("closed_loop", "unknown")  # the robot mode held, or the closed loop
HANDS = ("right", "left", "both", "unknown")
DIRECTIONS = ("forward", "back", "both", "unknown")
SPEEDS = ("self_selected", "fast", "slow")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.:+\-]*")  # an id: a dataset, trial or subject name
METADATA_VALUES: dict[str, tuple[str, ...] | re.Pattern] = {
    "dataset": _NAME,
    "trial_id": _NAME,
    "task": TASKS,
    "condition": CONDITIONS,
    "subject": _NAME,
    "hand": HANDS,
    "direction": DIRECTIONS,
    "speed": SPEEDS,
    "seed": re.compile(r"-?[0-9]+"),  # an integer
    "config_hash": re.compile(r"[0-9a-f]+"),  # hexadecimal
    "software_version": re.compile(r"[0-9A-Za-z][0-9A-Za-z.+_\-]*"),
}
# Keys the simulator writes that later stages read (the metrics take how each attempt ended from
# end_reason): checked like contract keys when present, so a damaged one is not taken at face value.
_REASONS = r"(?:path_done|patience)"
SIMULATION_VALUES: dict[str, re.Pattern] = {
    "end_reason": re.compile(rf"{_REASONS}(?:,{_REASONS})*"),
    "n_attempts": re.compile(r"[0-9]+"),
    "retries": re.compile(r"[0-9]+(?:,[0-9]+)*"),
    "start_effort": re.compile(r"[0-9]+\.[0-9]+(?:,[0-9]+\.[0-9]+)*"),
    "force_ceiling": re.compile(r"(?:(?:rotation|translation):[0-9]+\.[0-9]+(?:,(?:rotation|translation):[0-9]+\.[0-9]+)*)?"),
}
_CHECKED = {**METADATA_VALUES, **SIMULATION_VALUES}


def force_ceilings(value: str) -> dict[str, float]:
    """The simulator's ``force_ceiling`` value (``rotation:11.067``; "" = none) as {intent: newtons}."""
    return {intent: float(newtons) for intent, newtons in (item.split(":") for item in value.split(",") if item)}


_EXTRA_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")  # other keys become frame columns meta_<key>
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def metadata_problem(metadata: dict[str, str]) -> tuple[str, str] | None:
    """The first key of a ``trial`` metadata record that breaks the contract, and why; None if none does.

    Contract keys: the values of :data:`METADATA_VALUES` ("" = not recorded, except trial_id, which
    is required). Other keys: names of letters, digits, ``_ . -``; values without control characters.
    A key one character away from a contract key that is missing (``tusk`` without ``task``) is
    refused as a damaged key rather than kept as an extra one.
    """
    if not metadata.get("trial_id"):
        return "trial_id", "required key missing or empty"
    for key, value in metadata.items():
        if not isinstance(key, str) or not isinstance(value, str):
            return str(key), f"expected a string key and value, got {key!r}: {value!r}"
        allowed = _CHECKED.get(key)
        if allowed is None:
            if not _EXTRA_KEY.fullmatch(key):
                return key, "expected a key of letters, digits, '_', '.' or '-'"
            near = [k for k in _CHECKED if k not in metadata and len(k) == len(key) and sum(a != b for a, b in zip(k, key)) == 1]
            if near:
                return key, f"not a contract key, and {near[0]!r} is missing: a damaged key?"
            if _CONTROL.search(value):
                return key, f"expected text without control characters, got {value!r}"
        elif value == "":
            continue
        elif isinstance(allowed, tuple):
            if value not in allowed:
                return key, f"expected one of {list(allowed)} (or empty), got {value!r}"
        elif not allowed.fullmatch(value):
            kind = {"seed": "an integer", "config_hash": "a hexadecimal hash"}.get(
                key, f"{'a name' if allowed is _NAME else 'text'} matching {allowed.pattern}"
            )
            return key, f"expected {kind}, got {value!r}"
    return None


def _times(name: str, t_ns: np.ndarray) -> np.ndarray:
    t_ns = np.asarray(t_ns)
    if t_ns.ndim != 1 or not np.issubdtype(t_ns.dtype, np.integer):
        raise ValueError(f"{name}.t_ns must be a 1-D integer array of nanoseconds (got {t_ns.dtype}, shape {t_ns.shape})")
    return t_ns.astype(np.int64, copy=False)


def _matrix(name: str, values: np.ndarray, n: int, width: int) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if values.shape != (n, width):
        raise ValueError(f"{name} must have shape ({n}, {width}) (got {values.shape})")
    return values


@dataclass(frozen=True)
class WrenchSeries:
    """Wrench samples: ``force`` shape (n, 3) in N, ``torque`` shape (n, 3) in N·m."""

    t_ns: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    frame_id: str = "flange"

    def __post_init__(self):
        t = _times("wrench", self.t_ns)
        object.__setattr__(self, "t_ns", t)
        object.__setattr__(self, "force", _matrix("wrench.force", self.force, len(t), 3))
        object.__setattr__(self, "torque", _matrix("wrench.torque", self.torque, len(t), 3))

    def __len__(self) -> int:
        return len(self.t_ns)


@dataclass(frozen=True)
class PoseSeries:
    """Poses: ``position`` shape (n, 3) in m, ``orientation`` quaternions (x, y, z, w), shape (n, 4)."""

    t_ns: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    frame_id: str = "base"

    def __post_init__(self):
        t = _times("pose", self.t_ns)
        object.__setattr__(self, "t_ns", t)
        object.__setattr__(self, "position", _matrix("pose.position", self.position, len(t), 3))
        object.__setattr__(self, "orientation", _matrix("pose.orientation", self.orientation, len(t), 4))

    def __len__(self) -> int:
        return len(self.t_ns)

    @staticmethod
    def planar(t_ns, x, y, yaw, z=0.0, frame_id: str = "base") -> "PoseSeries":
        """Poses in the horizontal plane: yaw (rad) about the base z axis."""
        x = np.asarray(x, dtype=np.float64)
        yaw = np.asarray(yaw, dtype=np.float64)
        position = np.column_stack([x, np.asarray(y, dtype=np.float64), np.broadcast_to(z, x.shape)])
        zeros = np.zeros_like(yaw)
        orientation = np.column_stack([zeros, zeros, np.sin(yaw / 2), np.cos(yaw / 2)])
        return PoseSeries(t_ns, position, orientation, frame_id)

    def yaw(self) -> np.ndarray:
        """Rotation about the base z axis (rad), from the quaternion."""
        qx, qy, qz, qw = self.orientation.T
        return np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))


@dataclass(frozen=True, eq=False)
class LabelSeries:
    """String labels published at each change (``std_msgs/String``)."""

    t_ns: np.ndarray
    values: tuple[str, ...]

    def __post_init__(self):
        t = _times("labels", self.t_ns)
        object.__setattr__(self, "t_ns", t)
        values = tuple(self.values)
        if len(values) != len(t):
            raise ValueError(f"labels: {len(values)} values for {len(t)} times")
        if not all(isinstance(v, str) for v in values):
            raise ValueError("labels: every value must be a string")
        object.__setattr__(self, "values", values)

    def __eq__(self, other) -> bool:
        return isinstance(other, LabelSeries) and np.array_equal(self.t_ns, other.t_ns) and self.values == other.values

    def __len__(self) -> int:
        return len(self.t_ns)


@dataclass(frozen=True)
class JointSeries:
    """Joint angles (rad), shape (n, len(names)) (``sensor_msgs/JointState`` positions)."""

    t_ns: np.ndarray
    names: tuple[str, ...]
    position: np.ndarray

    def __post_init__(self):
        t = _times("joints", self.t_ns)
        object.__setattr__(self, "t_ns", t)
        object.__setattr__(self, "names", tuple(self.names))
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"joints.names must be distinct (got {list(self.names)})")
        object.__setattr__(self, "position", _matrix("joints.position", self.position, len(t), len(self.names)))

    def __len__(self) -> int:
        return len(self.t_ns)


@dataclass(frozen=True)
class TrialData:
    """One trial: what one MCAP file holds.

    ``predicted`` maps a recognizer name to its decisions; the name "" is the plain
    ``/intent/predicted`` topic, any other name goes to ``/intent/predicted/<name>``.
    """

    metadata: dict[str, str]
    wrench: WrenchSeries
    pose: PoseSeries
    mode: LabelSeries | None = None
    intent: LabelSeries | None = None
    predicted: dict[str, LabelSeries] = field(default_factory=dict)
    human_wrench: WrenchSeries | None = None
    object_pose: PoseSeries | None = None
    joints: JointSeries | None = None

    def __post_init__(self):
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in self.metadata.items()):
            raise ValueError("metadata keys and values must be strings")
