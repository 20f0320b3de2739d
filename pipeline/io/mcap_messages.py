"""The messages of the MCAP trial contract: their ``ros2msg`` definitions and their CDR payloads.

A trial file (pipeline/io/mcap_trial.py) carries four message types, one per role
(:data:`ROLE_TYPES`; DESIGN.md, "The MCAP trial contract"): WrenchStamped and PoseStamped, the
bulk of a trial, String for mode, intent and predicted labels, and JointState. The WrenchStamped
and PoseStamped CDR payloads have a fixed layout after the header's ``frame_id`` string, so they
are encoded (:func:`encode_stamped`) and decoded (:func:`decode_stamped`) in bulk with numpy;
JointState messages with fixed names are encoded in bulk too (:func:`encode_joint_states`).
String and JointState payloads are decoded by mcap-ros2's decoder, after their bytes are checked
here; the few String messages are encoded by mcap-ros2's serialiser when written
(pipeline/io/mcap_writer.py).

:class:`RawTopic` is one topic's messages as read from a file (pipeline/io/mcap_records.py):
log times and payloads, held by payload size so that each size is one numpy block.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap_ros2.decoder import DecoderFactory

from pipeline.core.errors import TrialFormatError
from pipeline.core.trial import JointSeries, LabelSeries


_SEP = "=" * 80

_HEADER = """builtin_interfaces/Time stamp
string frame_id"""

MSGDEFS: dict[str, str] = {
    "geometry_msgs/msg/WrenchStamped": f"""std_msgs/Header header
geometry_msgs/Wrench wrench
{_SEP}
MSG: std_msgs/Header
{_HEADER}
{_SEP}
MSG: geometry_msgs/Wrench
geometry_msgs/Vector3 force
geometry_msgs/Vector3 torque
{_SEP}
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
""",
    "geometry_msgs/msg/PoseStamped": f"""std_msgs/Header header
geometry_msgs/Pose pose
{_SEP}
MSG: std_msgs/Header
{_HEADER}
{_SEP}
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
{_SEP}
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
{_SEP}
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
""",
    "std_msgs/msg/String": "string data\n",
    "sensor_msgs/msg/JointState": f"""std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
{_SEP}
MSG: std_msgs/Header
{_HEADER}
""",
}

# Role -> message type of the contract (DESIGN.md, "The MCAP trial contract").
ROLE_TYPES: dict[str, str] = {
    "wrench": "geometry_msgs/msg/WrenchStamped",
    "pose": "geometry_msgs/msg/PoseStamped",
    "mode": "std_msgs/msg/String",
    "intent": "std_msgs/msg/String",
    "predicted": "std_msgs/msg/String",
    "human_wrench": "geometry_msgs/msg/WrenchStamped",
    "object_pose": "geometry_msgs/msg/PoseStamped",
    "joints": "sensor_msgs/msg/JointState",
}

# Required keys of the dict-encoded messages; mcap-ros2 would silently write zeros for missing ones.
_REQUIRED_FIELDS: dict[str, dict] = {
    "std_msgs/msg/String": {"data": None},
    "sensor_msgs/msg/JointState": {
        "header": {"stamp": {"sec": None, "nanosec": None}, "frame_id": None},
        "name": None,
        "position": None,
        "velocity": None,
        "effort": None,
    },
}

_CDR_LE = b"\x00\x01\x00\x00"
_N_FLOATS = {"geometry_msgs/msg/WrenchStamped": 6, "geometry_msgs/msg/PoseStamped": 7}
# Message types whose payload starts with a std_msgs/Header (their stamp follows the 4-byte CDR encapsulation).
_STAMPED = frozenset({*_N_FLOATS, "sensor_msgs/msg/JointState"})


def check_fields(msg_type: str, message: dict, required: dict | None = None, path: str = "") -> None:
    """Raise ValueError naming the first field of ``message`` that the definition needs but is missing."""
    spec = _REQUIRED_FIELDS[msg_type] if required is None else required
    if not isinstance(message, dict):
        raise ValueError(f"{msg_type}: {path or 'message'}: expected a mapping, got {type(message).__name__}")
    for key, sub in spec.items():
        if key not in message:
            raise ValueError(f"{msg_type}: missing field {path}{key}")
        if sub is not None:
            check_fields(msg_type, message[key], sub, f"{path}{key}.")


def _frame_layout(frame_id: str) -> tuple[bytes, int]:
    """Header bytes after the stamp (frame_id string) and the offset of the first float64."""
    raw = frame_id.encode() + b"\x00"
    string_bytes = struct.pack("<I", len(raw)) + raw
    end = 8 + len(string_bytes)  # body offset after stamp + string
    return string_bytes, -(-end // 8) * 8


def encode_stamped(t_ns: np.ndarray, frame_id: str, values: np.ndarray) -> np.ndarray:
    """CDR payloads of WrenchStamped (6 values) or PoseStamped (7 values), one row of bytes per message."""
    n, width = values.shape
    string_bytes, float_at = _frame_layout(frame_id)
    size = 4 + float_at + 8 * width
    out = np.zeros((n, size), dtype=np.uint8)
    out[:, :4] = np.frombuffer(_CDR_LE, dtype=np.uint8)
    sec, nanosec = np.divmod(t_ns, 1_000_000_000)
    out[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
    out[:, 8:12] = nanosec.astype("<u4").view(np.uint8).reshape(n, 4)
    out[:, 12 : 12 + len(string_bytes)] = np.frombuffer(string_bytes, dtype=np.uint8)
    out[:, 4 + float_at :] = np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(n, 8 * width)
    return out


def decode_stamped(payloads: list[bytes], width: int, source: str, topic: str) -> np.ndarray:
    """Float fields of WrenchStamped/PoseStamped payloads, shape (n, width); header stamps are ignored."""
    return _decode_stamped_blocks(_blocks_of(payloads), len(payloads), width, source, topic)


def _decode_stamped_blocks(blocks: dict[int, tuple[np.ndarray, np.ndarray]], n: int, width: int, source: str, topic: str) -> np.ndarray:
    """``decode_stamped`` of payloads held by size (``RawTopic.blocks``), sizes in ascending order.

    Every payload is checked: little-endian CDR encapsulation, and a frame_id string whose length
    puts the float64 fields exactly at the payload's end.
    """
    out = np.empty((n, width), dtype=np.float64)
    for size in sorted(blocks):
        rows, block = blocks[size]
        if size < 16 or not (block[:, 1] == 1).all() or (block[:, 0] != 0).any():
            raise TrialFormatError(source, topic, "expected little-endian CDR payloads (encapsulation 00 01)")
        str_len = block[:, 12:16].copy().view("<u4")[:, 0]
        float_at = 4 + (-(-(8 + 4 + str_len.astype(np.int64)) // 8) * 8)
        if not (float_at + 8 * width == size).all():
            raise TrialFormatError(source, topic, f"payload of {size} bytes does not hold {width} float64 fields")
        start = int(float_at[0])
        out[rows] = block[:, start:].copy().view("<f8").reshape(len(rows), width)
    return out


def encode_joint_states(t_ns: np.ndarray, names: tuple[str, ...], position: np.ndarray) -> np.ndarray:
    """CDR payloads of JointState messages with fixed names, positions only (empty velocity, effort).

    With the names fixed every message has the same layout, so all are encoded at once.
    """

    def align(offset: int, to: int) -> int:
        return -(-offset // to) * to

    head = bytearray(b"\x01\x00\x00\x00\x00")  # frame_id "" (length 1, NUL), body offsets 8..12
    offset = 13
    pad = align(offset, 4) - offset
    head += b"\x00" * pad + struct.pack("<I", len(names))
    offset += pad + 4
    for name in names:
        raw = name.encode() + b"\x00"
        pad = align(offset, 4) - offset
        head += b"\x00" * pad + struct.pack("<I", len(raw)) + raw
        offset += pad + 4 + len(raw)
    pad = align(offset, 4) - offset
    head += b"\x00" * pad + struct.pack("<I", len(names))
    offset += pad + 4
    pad = align(offset, 8) - offset if names else 0
    head += b"\x00" * pad
    offset += pad
    float_at = offset
    offset += 8 * len(names)
    tail = b""
    for _ in ("velocity", "effort"):
        pad = align(offset, 4) - offset
        tail += b"\x00" * pad + struct.pack("<I", 0)
        offset += pad + 4
    n = len(t_ns)
    out = np.zeros((n, 4 + offset), dtype=np.uint8)
    out[:, :4] = np.frombuffer(_CDR_LE, dtype=np.uint8)
    sec, nanosec = np.divmod(t_ns, 1_000_000_000)
    out[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
    out[:, 8:12] = nanosec.astype("<u4").view(np.uint8).reshape(n, 4)
    out[:, 12 : 4 + float_at] = np.frombuffer(bytes(head), dtype=np.uint8)
    out[:, 4 + float_at : 4 + float_at + 8 * len(names)] = (
        np.ascontiguousarray(position, dtype="<f8").view(np.uint8).reshape(n, 8 * len(names))
    )
    out[:, 4 + float_at + 8 * len(names) :] = np.frombuffer(tail, dtype=np.uint8)
    return out


@dataclass(frozen=True)
class RawTopic:
    """Messages of one topic in file order: ``log_time`` ns and CDR payloads, held by size.

    ``blocks`` maps a payload size to ``(rows, data)``: ``data[i]`` (a row of a ``(len(rows), size)``
    uint8 array) is the payload of message ``rows[i]``, rows ascending. ``payloads`` gives them as bytes.
    """

    msg_type: str
    t_ns: np.ndarray
    blocks: dict[int, tuple[np.ndarray, np.ndarray]]

    @property
    def payloads(self) -> list[bytes]:
        out = [b""] * len(self.t_ns)
        for rows, data in self.blocks.values():
            for row, payload in zip(rows.tolist(), data):
                out[row] = payload.tobytes()
        return out

    @staticmethod
    def from_payloads(msg_type: str, t_ns, payloads: list[bytes]) -> "RawTopic":
        return RawTopic(msg_type, np.asarray(t_ns, dtype=np.int64), _blocks_of(payloads))


def _blocks_of(payloads: list[bytes]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Payloads grouped by size (``RawTopic.blocks``)."""
    lengths = np.fromiter((len(p) for p in payloads), dtype=np.int64, count=len(payloads))
    blocks = {}
    for size in np.unique(lengths).tolist():
        rows = np.flatnonzero(lengths == size)
        data = np.frombuffer(b"".join(payloads[i] for i in rows), dtype=np.uint8).reshape(len(rows), size)
        blocks[size] = (rows, data)
    return blocks


def _check_encapsulation(source: Path, topic: str, raw: RawTopic) -> None:
    """Every payload starts with a plain CDR encapsulation header: 00 00 (big-endian) or 00 01 (little-endian)."""
    for rows, block in raw.blocks.values():
        bad = (block[:, 0] != 0) | (block[:, 1] > 1) if block.shape[1] >= 4 else np.ones(len(rows), dtype=bool)
        if bad.any():
            i = int(np.argmax(bad))
            row = int(rows[i])
            raise TrialFormatError(
                source,
                topic,
                f"message {row} (log time {int(raw.t_ns[row])} ns): expected a CDR "
                f"encapsulation header 00 00 or 00 01, got {block[i, :4].tobytes().hex(' ')}",
            )


def _decode_strings(source: Path, topic: str, raw: RawTopic) -> LabelSeries:
    """std_msgs/String payloads decoded by mcap-ros2; each must be a CDR header and one NUL-terminated string
    (followed by at most 3 zero bytes of padding, as DDS pads payloads to 4 bytes)."""
    _check_encapsulation(source, topic, raw)
    for size, (rows, block) in raw.blocks.items():
        if size < 9:
            bad = np.ones(len(rows), dtype=bool)
        else:
            little = block[:, 1] == 1
            length = np.where(little, block[:, 4:8].copy().view("<u4")[:, 0], block[:, 4:8].copy().view(">u4")[:, 0])
            end = 8 + length.astype(np.int64)  # where the string ends
            bad = (length < 1) | (end > size) | (end < size - 3)
            ok = np.flatnonzero(~bad)
            bad[ok] |= block[ok, end[ok] - 1] != 0  # the terminating NUL
            bad[ok] |= ((np.arange(size) >= end[ok, None]) & (block[ok] != 0)).any(axis=1)  # padding of zeros
        if bad.any():
            i = int(np.argmax(bad))
            row = int(rows[i])
            raise TrialFormatError(
                source,
                topic,
                f"message {row} (log time {int(raw.t_ns[row])} ns): expected one "
                f"NUL-terminated string filling the payload, got {block[i].tobytes()[4:]!r}",
            )
    decoder = DecoderFactory().decoder_for("cdr", _schema_stub(raw.msg_type))
    try:
        values = tuple(decoder(p).data for p in raw.payloads)
    except Exception as exc:
        raise TrialFormatError(source, topic, f"undecodable std_msgs/String ({exc})") from None
    return LabelSeries(raw.t_ns, values)


def _joint_state_arrays(payload: np.ndarray) -> list[tuple[int, int]] | None:
    """Byte offsets and lengths of the position, velocity and effort float64s of one little-endian
    ``sensor_msgs/JointState`` payload, walking it as mcap-ros2's CDR reader does; None if the walk
    does not end exactly at the payload's end."""
    raw = payload.tobytes()
    size = len(raw)

    def aligned(offset: int, to: int) -> int:
        return 4 + -(-(offset - 4) // to) * to  # CDR alignment counts from the body, after 4 bytes

    def count_at(offset: int) -> tuple[int, int]:
        offset = aligned(offset, 4)
        if offset + 4 > size:
            raise IndexError
        return int.from_bytes(raw[offset : offset + 4], "little"), offset + 4

    try:
        length, at = count_at(4 + 8)  # frame_id, after the stamp
        n_names, at = count_at(at + length)
        for _ in range(n_names):
            length, at = count_at(at)
            at += length
        arrays = []
        for _ in ("position", "velocity", "effort"):
            count, at = count_at(at)
            if count:
                at = aligned(at, 8)
            arrays.append((at, count))
            at += 8 * count
    except IndexError:
        return None
    return arrays if at == size else None


def _decode_joint_states(source: Path, topic: str, raw: RawTopic) -> JointSeries:
    """JointState messages → :class:`JointSeries`: the joints the first message names, looked up by
    name in every message.

    Every message must name the same joints as the first one (in any order), each once, with one
    position per name (velocity and effort empty or one per name); anything else is refused naming
    the message (index in the topic, log time). For each payload size the first payload is decoded
    by mcap-ros2's decoder. Every payload of that size whose bytes equal the first one's everywhere
    except the stamp and the float64 arrays has the same frame_id, names and array lengths, so its
    positions are read in bulk where the first one's lie (checked against the decoder's values);
    any other payload is decoded by mcap-ros2's decoder. Positions are put in the order of the first
    message's names: one row per message.
    """
    _check_encapsulation(source, topic, raw)
    decoder = DecoderFactory().decoder_for("cdr", _schema_stub(raw.msg_type))

    def where(row: int) -> str:
        return f"message {row} (log time {int(raw.t_ns[row])} ns)"

    def decode(row: int, payload: bytes):
        try:
            return decoder(payload)
        except Exception as exc:
            raise TrialFormatError(
                source, topic, f"{where(row)}: undecodable sensor_msgs/JointState ({type(exc).__name__}: {exc})"
            ) from None

    def order(row: int, message, names: tuple[str, ...] | None) -> list[int]:
        """Where each of ``names`` (the first message's) is in this message's arrays."""
        own = list(message.name)
        if len(set(own)) != len(own):
            twice = next(name for name in own if own.count(name) > 1)
            raise TrialFormatError(source, topic, f"{where(row)}: joint {twice!r} named twice in {own}")
        if len(message.position) != len(own):
            raise TrialFormatError(source, topic, f"{where(row)}: {len(message.position)} positions for the {len(own)} names {own}")
        for array in ("velocity", "effort"):
            k = len(getattr(message, array))
            if k not in (0, len(own)):
                raise TrialFormatError(
                    source, topic, f"{where(row)}: {k} {array} values for the {len(own)} names {own} (expected none or one per name)"
                )
        names = tuple(own) if names is None else names
        if set(own) != set(names):
            missing, extra = [x for x in names if x not in own], [x for x in own if x not in names]
            raise TrialFormatError(
                source, topic, f"{where(row)}: names {own} are not the first message's {list(names)} (missing {missing}, extra {extra})"
            )
        return [own.index(name) for name in names]

    n = len(raw.t_ns)
    first_rows, first_block = next((rows, block) for rows, block in raw.blocks.values() if rows[0] == 0)
    first_message = decode(0, first_block[0].tobytes())
    names = tuple(first_message.name)
    order(0, first_message, None)
    position = np.empty((n, len(names)), dtype=np.float64)
    for size in sorted(raw.blocks):
        rows, block = raw.blocks[size]
        row0 = int(rows[0])
        first = first_message if row0 == 0 else decode(row0, block[0].tobytes())
        columns = order(row0, first, names)
        arrays = _joint_state_arrays(block[0]) if block[0, 1] & 1 else None  # little-endian CDR only
        same = np.zeros(len(rows), dtype=bool)
        if arrays is not None and all(
            block[0, at : at + 8 * count].tobytes() == np.asarray(values, dtype="<f8").tobytes()
            for (at, count), values in zip(arrays, (first.position, first.velocity, first.effort))
        ):
            fixed = np.ones(size, dtype=bool)
            fixed[4:12] = False  # stamp
            for at, count in arrays:
                fixed[at : at + 8 * count] = False
            same = (block[:, fixed] == block[0, fixed]).all(axis=1)
            at, count = arrays[0]
            values = block[same, at : at + 8 * count].copy().view("<f8").reshape(int(same.sum()), count)
            position[rows[same]] = values[:, columns]
        for i in np.flatnonzero(~same).tolist():
            row = int(rows[i])
            message = decode(row, block[i].tobytes())
            position[row] = np.asarray(message.position, dtype=np.float64)[order(row, message, names)]
    return JointSeries(raw.t_ns, names, position)


def _header_stamps(found: RawTopic, source: str, topic: str) -> np.ndarray:
    """``header.stamp`` (sec, nanosec) of every message of a stamped topic, as int64 nanoseconds."""
    out = np.empty(len(found.t_ns), dtype=np.int64)
    for size in sorted(found.blocks):
        rows, block = found.blocks[size]
        if size < 12:
            raise TrialFormatError(source, topic, f"expected a header stamp in every message, got a {size}-byte payload")
        sec = block[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
        nanosec = block[:, 8:12].copy().view("<u4")[:, 0].astype(np.int64)
        bad = (sec < 0) | (nanosec >= 1_000_000_000)
        if bad.any():
            i = int(rows[np.flatnonzero(bad)[0]])
            raise TrialFormatError(
                source,
                f"{topic} header.stamp",
                f"expected sec >= 0 and nanosec < 1e9, got {int(sec[bad][0])} s {int(nanosec[bad][0])} ns at message {i}",
            )
        out[rows] = sec * 1_000_000_000 + nanosec
    return out


def _schema_stub(msg_type: str):
    from mcap.records import Schema

    return Schema(id=1, name=msg_type, encoding="ros2msg", data=MSGDEFS[msg_type].encode())
