"""The MCAP trial contract: one trial per file, ROS 2 profile, CDR messages, ``ros2msg`` schemas.

Layers (like the mcap library): message definitions and CDR payloads (pipeline/io/mcap_messages.py)
→ the file's records, written (pipeline/io/mcap_writer.py, :func:`write_trial`) or checked and
read (pipeline/io/mcap_structure.py, then pipeline/io/mcap_records.py) → a :class:`TrialData`,
here: :func:`read_trial` maps the contract's roles (wrench, pose, mode, intent, predicted labels,
human wrench, object pose, joint states) to topics and decodes each; :func:`describe` summarises
a file for ``pipeline inspect``.

Times: ``log_time`` = ``publish_time`` = header stamp, integer nanoseconds. The reader uses
``log_time`` for every topic (String messages have no header), or the header stamp where a
dataset's ``time_base`` asks for it.

A recording truncated by a crash (no footer, or a chunk cut short) is **rejected** with an error
naming the file; it is not partially recovered (README, "Damaged recordings").
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path

import numpy as np

from pipeline.core.errors import TrialFormatError
from pipeline.core.trial import DEFAULT_TOPICS, JointSeries, LabelSeries, PoseSeries, TrialData, WrenchSeries
from pipeline.io.mcap_messages import (
    _N_FLOATS,
    _STAMPED,
    ROLE_TYPES,
    RawTopic,
    _decode_joint_states,
    _decode_stamped_blocks,
    _decode_strings,
    _header_stamps,
)
from pipeline.io.mcap_records import _read_records

log = logging.getLogger(__name__)


def _typed(source: Path, raw: dict[str, RawTopic], topic: str, role: str, required: bool) -> RawTopic | None:
    found = raw.get(topic)
    if found is None:
        if required:
            has = ", ".join(f"{t} ({r.msg_type})" for t, r in sorted(raw.items())) or "none"
            raise TrialFormatError(
                source,
                topic,
                f"required topic missing (expected {ROLE_TYPES[role]}; the file has: "
                f"{has}; set datasets.<name>.topics.{role} to the one that carries it)",
            )
        return None
    if found.msg_type != ROLE_TYPES[role]:
        raise TrialFormatError(source, topic, f"expected message type {ROLE_TYPES[role]}, got {found.msg_type}")
    return found


TIME_BASES = ("log_time", "header_stamp")


def read_trial(
    path: str | Path,
    topics: dict[str, str] | None = None,
    required: Iterable[str] = ("wrench", "pose"),
    default_metadata: dict[str, str] | None = None,
    time_base: str = "log_time",
    default_trial_id: str | None = None,
) -> TrialData:
    """Read one trial file back into a :class:`TrialData`.

    ``topics`` renames roles (a dataset's config); ``required`` lists roles that must be present.
    ``time_base``: the time of a message with a header (wrench, pose, joint states) is its
    ``log_time`` or its ``header.stamp`` (the sensor's own time; String topics, which have no
    header, keep their ``log_time``).
    The ``trial`` metadata record is required unless ``default_metadata`` is given (a dataset's
    ``trial_metadata``): a file without one then takes those values, ``default_trial_id`` (default:
    the file's name) as the trial id and ``metadata_from: config``, and a warning says so. Values are returned as stored (no validation
    of finiteness or timing: that is the ingest's job, where the limits are configured).
    """
    path = Path(path)
    if time_base not in TIME_BASES:
        raise ValueError(f"time_base must be one of {TIME_BASES} (got {time_base!r})")
    topics = {**DEFAULT_TOPICS, **(topics or {})}
    raw, metadata = _read_records(path)
    if time_base == "header_stamp":
        raw = {
            topic: replace(found, t_ns=_header_stamps(found, str(path), topic)) if found.msg_type in _STAMPED else found
            for topic, found in raw.items()
        }
    if "trial" not in metadata:
        if default_metadata is None:
            raise TrialFormatError(
                path,
                "metadata",
                "expected a Metadata record named 'trial' (or give the dataset a trial_metadata section to take it from the config)",
            )
        trial_id = default_trial_id or path.stem
        metadata["trial"] = {"trial_id": trial_id, **default_metadata, "metadata_from": "config"}
        log.warning(
            "%s: no 'trial' Metadata record; trial_id %r and %s taken from the dataset's config",
            path,
            trial_id,
            ", ".join(f"{k}={v!r}" for k, v in sorted(default_metadata.items())) or "no other keys",
        )
    required = set(required)

    def stamped(role: str):
        found = _typed(path, raw, topics[role], role, role in required)
        if found is None:
            return None
        values = _decode_stamped_blocks(found.blocks, len(found.t_ns), _N_FLOATS[found.msg_type], str(path), topics[role])
        if role in ("wrench", "human_wrench"):
            return WrenchSeries(found.t_ns, values[:, :3], values[:, 3:])
        return PoseSeries(found.t_ns, values[:, :3], values[:, 3:])

    def labels(role: str, topic: str | None = None):
        topic = topic or topics[role]
        found = _typed(path, raw, topic, role, role in required)
        return None if found is None else _decode_strings(path, topic, found)

    prefix = topics["predicted"]
    predicted = {}
    for topic in sorted(raw):
        if topic == prefix or topic.startswith(prefix + "/"):
            predicted[topic[len(prefix) + 1 :]] = labels("predicted", topic)

    joints = None
    found = _typed(path, raw, topics["joints"], "joints", "joints" in required)
    if found is not None:
        joints = _decode_joint_states(path, topics["joints"], found)

    # every series in log-time order: MCAP lets a writer put messages late in the file (a bag's
    # late wrench messages); equal times are left for the ingest to refuse
    return TrialData(
        metadata=metadata["trial"],
        wrench=_log_time_order(stamped("wrench")),
        pose=_log_time_order(stamped("pose")),
        mode=_log_time_order(labels("mode")),
        intent=_log_time_order(labels("intent")),
        predicted={name: _log_time_order(series) for name, series in predicted.items()},
        human_wrench=_log_time_order(stamped("human_wrench")),
        object_pose=_log_time_order(stamped("object_pose")),
        joints=_log_time_order(joints),
    )


def _log_time_order(series):
    """``series`` (a Wrench/Pose/Label/JointSeries or None) with its messages sorted by time (stable)."""
    if series is None or len(series.t_ns) < 2 or bool((np.diff(series.t_ns) >= 0).all()):
        return series
    order = np.argsort(series.t_ns, kind="stable")
    if isinstance(series, LabelSeries):
        return LabelSeries(series.t_ns[order], tuple(series.values[i] for i in order))
    if isinstance(series, JointSeries):
        return JointSeries(series.t_ns[order], series.names, series.position[order])
    if isinstance(series, WrenchSeries):
        return WrenchSeries(series.t_ns[order], series.force[order], series.torque[order], series.frame_id)
    return PoseSeries(series.t_ns[order], series.position[order], series.orientation[order], series.frame_id)


def describe(path: str | Path) -> str:
    """A JSON summary of a trial file (topics, types, counts, metadata), for ``pipeline inspect``."""
    raw, metadata = _read_records(Path(path))
    topics = {t: {"type": r.msg_type, "messages": len(r.t_ns)} for t, r in sorted(raw.items())}
    return json.dumps({"file": str(path), "topics": topics, "metadata": metadata}, indent=2, sort_keys=True)
