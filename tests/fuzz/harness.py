"""Fuzzing the ingest of MCAP trials (nothing silent).

Seeded mutants of a small trial written by the pipeline's own writer (``write_trial``, once zstd-
and once un-compressed) go through ``pipeline.io.ingest.ingest`` in a worker process, one at a time
with a time limit each; every outcome is classified:

- ``refused``: the project's own error (:class:`pipeline.core.errors.PipelineError`), one line;
- ``identical``: accepted, frames equal to the unmutated trial's;
- ``explained``: accepted with a change the mutation explains: only for ``payload`` mutants (the
  file rewritten consistently, CRCs recomputed), and only the columns the flipped message feeds
  (a wrench payload: fx..tz; a pose: x, y, yaw; a joint state: ty), at the ticks that take it;
- ``silent``: accepted with any other change (a label, metadata, a value the damage does not
  explain);
- ``escaped``: any other exception;
- ``hang``: no answer within the time limit (the worker is killed and a new one started).

Files (``BASES``): ``zstd`` and ``none`` as the writer writes them (chunk, summary and data section
CRCs), and ``zstd_no_data_crc``, the zstd file with its DataEnd CRC zeroed, as files written before
the data section CRC (or by mcap's ``Writer`` with its defaults) are: there the Header, Metadata
and message index records have no CRC, only the structure checks. A metadata value flipped into
another valid one (``s01`` -> ``s00``) cannot be told from the truth in such a file; those show as
``silent`` in that file's row, and only there.

Kinds of mutants (``KINDS``): ``flip`` (1-4 random bytes XORed anywhere), ``truncate`` (the file
cut at a random length), ``duplicate_chunk`` (a Chunk record, with its message indexes, inserted
again after itself or before the DataEnd record), ``payload`` (one bit of a message payload in
an uncompressed chunk, the chunk CRC and the data section CRC recomputed: a self-consistent file
with one wrong value, which only the content checks can catch), ``sweep`` (single-bit flips
outside the chunks, at evenly spaced positions over the header, metadata, message indexes,
summary and footer of both files).

``tests/fuzz/run.py`` is the command line; ``tests/fuzz/test_fuzz.py`` runs a bounded version.
"""

from __future__ import annotations

import multiprocessing
import re
import struct
import sys
import traceback
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

KINDS = ("flip", "truncate", "duplicate_chunk", "payload", "sweep")
BASES = ("zstd", "none", "zstd_no_data_crc")
WRITTEN = ("zstd", "none")  # as the pipeline writes them
SHARES = {"flip": 0.3, "truncate": 0.1, "duplicate_chunk": 0.05, "payload": 0.3, "sweep": 0.25}
OUTCOMES = ("refused", "identical", "explained", "silent", "escaped", "hang")
MS = 1_000_000
DATASET = {
    "max_gap_ms": 200,
    "calibration": {"offsets": {"fx": -3.6, "fy": 3.0, "fz": -14.5}, "ty_correction": "running2hmms", "joint7_name": "J7"},
}
WRENCH = ("fx", "fy", "fz", "tx", "ty", "tz")
EXPLAINS = {"wrench": WRENCH, "pose": ("x", "y", "yaw"), "joints": ("ty",)}  # role -> columns its payloads feed
MEMORY_LIMIT = 3 << 30  # address space of the worker: a runaway allocation fails there, not on the machine


# ----------------------------------------------------------------------------- the trial and its layout


def base_trial():
    """A small trial with every topic of the contract: 2 s of 100 Hz wrench, pose and joint states, labels."""
    from pipeline.core.trial import JointSeries, LabelSeries, PoseSeries, TrialData, WrenchSeries

    rng = np.random.default_rng(15)
    n = 200
    t = (np.arange(n) * 10 * MS).astype(np.int64)
    force = rng.normal(0, 5, size=(n, 3)) + [3.6, -3.0, 14.5]
    torque = rng.normal(0, 1, size=(n, 3))
    aux = t[::4]
    metadata = {
        "dataset": "fuzz",
        "trial_id": "fuzz_00",
        "task": "COMBINED",
        "condition": "closed_loop",
        "subject": "s01",
        "hand": "right",
        "direction": "forward",
        "speed": "self_selected",
        "seed": "2016",
        "config_hash": "e44098f4ac87e924",
        "software_version": "0.4.0",
        "end_reason": "path_done",
        "recognizer": "4HMMs",
    }

    def labels(pairs):
        return LabelSeries(np.array([k for _, k in pairs], dtype=np.int64) * 10 * MS, tuple(v for v, _ in pairs))

    return TrialData(
        metadata=metadata,
        wrench=WrenchSeries(t, force, torque),
        pose=PoseSeries.planar(t, np.linspace(0, 0.3, n), np.linspace(0, 0.1, n), np.linspace(0, 0.5, n)),
        mode=labels([("impedance", 0), ("rotation", 50), ("translation", 120)]),
        intent=labels([("rest", 0), ("rotation", 40), ("translation", 110), ("rest", 180)]),
        predicted={"4HMMs": labels([("impedance", 0), ("rotation", 52), ("translation", 125)]), "": labels([("rotation", 30)])},
        human_wrench=WrenchSeries(aux, rng.normal(size=(len(aux), 3)), rng.normal(size=(len(aux), 3)), "world"),
        object_pose=PoseSeries.planar(aux, rng.normal(size=len(aux)), rng.normal(size=len(aux)), rng.normal(size=len(aux))),
        joints=JointSeries(t, ("J1", "J7"), np.column_stack([np.linspace(-1, 1, n), np.linspace(-1.8, 0.6, n)])),
    )


@dataclass
class Base:
    """One unmutated file and where things are in it."""

    name: str
    data: bytes
    chunks: list[tuple[int, int]]  # (start, end) of each Chunk record in the file
    indexes: list[tuple[int, int]]  # (start, end) of each chunk's message index records
    data_end: int  # position of the DataEnd record
    regions: list[tuple[int, int, str]] = field(default_factory=list)  # (start, end, record) of every top-level record
    payloads: list[tuple[int, int, str, int, int, int, int]] = field(default_factory=list)
    # (start, end, topic, index in topic, log time, next log time of the topic or -1, chunk number) of
    # each message payload, where the chunk is uncompressed


def _u(data, at, size):
    return int.from_bytes(data[at : at + size], "little")


def describe_file(name: str, data: bytes) -> Base:
    from pipeline.io.mcap_structure import _layout

    layout = _layout(Path(name), data)
    chunks = [(c.offset, c.offset + c.length) for c in layout.chunks]
    indexes = []
    for k, (_, end) in enumerate(chunks):
        stop = chunks[k + 1][0] if k + 1 < len(chunks) else None
        pos = end
        while data[pos] == 0x07 and (stop is None or pos < stop):  # MessageIndex records after the chunk
            pos += 9 + _u(data, pos + 1, 8)
        indexes.append((end, pos))
    summary_start = _u(data, len(data) - 8 - 29 + 9, 8)
    base = Base(name, data, chunks, indexes, summary_start - 13)
    from pipeline.io.mcap_structure import _opcode_name

    pos = 8
    while pos < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        base.regions.append((pos, pos + 9 + length, ("summary " if pos >= summary_start else "") + _opcode_name(opcode)))
        pos += 9 + length
    topics = {c.id: c.topic for c in layout.summary.channels.values()}
    seen: dict[str, list[list[int]]] = {}
    for number, chunk in enumerate(layout.chunks):
        if chunk.compression:
            continue
        pos, end = chunk.records
        while pos < end:
            opcode, length = struct.unpack_from("<BQ", data, pos)
            if opcode == 0x05:
                channel, log_time = struct.unpack_from("<H", data, pos + 9)[0], _u(data, pos + 9 + 6, 8)
                entry = [pos + 9 + 22, pos + 9 + length, topics[channel], 0, log_time, -1, number]
                seen.setdefault(topics[channel], []).append(entry)
            pos += 9 + length
    for entries in seen.values():
        for k, entry in enumerate(entries):
            entry[3] = k
            entry[5] = entries[k + 1][4] if k + 1 < len(entries) else -1
        base.payloads.extend(tuple(e) for e in entries)
    base.payloads.sort()
    return base


def write_bases(workdir: Path) -> dict[str, Base]:
    from mcap.writer import CompressionType

    from pipeline.core.trial import DEFAULT_TOPICS
    from pipeline.io import mcap_writer

    trial = base_trial()
    bases = {}
    for name, compression in (("zstd", CompressionType.ZSTD), ("none", CompressionType.NONE)):
        path = workdir / f"base_{name}.mcap"
        with open(path, "wb") as f:  # write_trial's records, in chunks of 4 KiB so that there are several
            writer = mcap_writer.TrialWriter(f, dict(DEFAULT_TOPICS), compression, chunk_size=4096)
            _write_trial_records(writer, trial)
        bases[name] = describe_file(str(path), path.read_bytes())
    data = bytearray(bases["zstd"].data)
    data[bases["zstd"].data_end + 9 : bases["zstd"].data_end + 13] = bytes(4)  # DataEnd.data_section_crc = 0: not written
    path = workdir / "base_zstd_no_data_crc.mcap"
    path.write_bytes(bytes(data))
    bases["zstd_no_data_crc"] = describe_file(str(path), bytes(data))
    return bases


def _write_trial_records(writer, trial) -> None:
    """``write_trial``'s sequence of records for ``trial`` (pipeline/io/mcap_writer.py), on a given writer."""
    from pipeline.core.trial import DEFAULT_TOPICS as topics
    from pipeline.io import mcap_writer
    from pipeline.io.mcap_messages import ROLE_TYPES

    writer.write_metadata("trial", dict(trial.metadata))
    mcap_writer._write_stamped(writer, topics["wrench"], ROLE_TYPES["wrench"], trial.wrench)
    mcap_writer._write_stamped(writer, topics["pose"], ROLE_TYPES["pose"], trial.pose)
    mcap_writer._write_stamped(writer, topics["human_wrench"], ROLE_TYPES["human_wrench"], trial.human_wrench)
    mcap_writer._write_stamped(writer, topics["object_pose"], ROLE_TYPES["object_pose"], trial.object_pose)
    labels = [(topics["mode"], trial.mode), (topics["intent"], trial.intent)]
    labels += [(mcap_writer._labels_topic(topics, name), s) for name, s in sorted(trial.predicted.items())]
    for topic, series in labels:
        for seq, (t, value) in enumerate(zip(series.t_ns.tolist(), series.values)):
            writer.write_dict(topic, "std_msgs/msg/String", t, {"data": value}, seq)
    mcap_writer._write_joints(writer, topics["joints"], trial.joints)
    writer.finish()


# ----------------------------------------------------------------------------- mutants


def where(base: Base, at: int) -> str:
    """The record holding byte ``at`` of ``base``."""
    if at < 8 or at >= len(base.data) - 8:
        return "magic"
    start, _, name = next(r for r in base.regions if r[0] <= at < r[1])
    return f"{name} record at byte {start}"


@dataclass(frozen=True)
class Mutant:
    id: int
    kind: str
    base: str
    what: str  # how it was made, e.g. "bit 3 of byte 1234"
    explain: tuple | None = None  # payload mutants: (role, topic, index, log time, next log time)


def _recrc(data: bytearray, base: Base, chunk_number: int) -> None:
    """Recompute the CRC of one uncompressed chunk and the data section CRC (the summary CRC does not cover them)."""
    start, _ = base.chunks[chunk_number]
    records_len_at = start + 9 + 8 + 8 + 8 + 4 + 4  # compression "" (length 0), then the records' length
    records = data[records_len_at + 8 : records_len_at + 8 + _u(data, records_len_at, 8)]
    data[start + 9 + 24 : start + 9 + 28] = struct.pack("<I", zlib.crc32(records))
    data[base.data_end + 9 : base.data_end + 13] = struct.pack("<I", zlib.crc32(bytes(data[: base.data_end])))


def _role(topic: str) -> str:
    from pipeline.core.trial import DEFAULT_TOPICS

    for role, name in DEFAULT_TOPICS.items():
        if topic == name or (role == "predicted" and topic.startswith(name + "/")):
            return role
    return "?"


def _outside_chunks(base: Base) -> list[int]:
    inside = np.zeros(len(base.data), dtype=bool)
    for start, end in base.chunks:
        inside[start:end] = True
    return np.flatnonzero(~inside).tolist()


def plan(n: int, seed: int, bases: dict[str, Base]) -> list[tuple[str, int]]:
    """(kind, number within the kind) of the ``n`` mutants: each kind gets its share (SHARES)."""
    counts = {kind: int(n * SHARES[kind]) for kind in KINDS}
    counts["flip"] += n - sum(counts.values())
    return [(kind, k) for kind in KINDS for k in range(counts[kind])]


def make_mutant(mutant_id: int, kind: str, k: int, count: int, seed: int, bases: dict[str, Base]) -> tuple[Mutant, bytes]:
    """Mutant ``k`` of ``count`` of a kind; deterministic in (seed, id)."""
    rng = np.random.default_rng([seed, mutant_id])
    names = sorted(bases)
    if kind == "sweep":  # evenly spaced over the bits outside chunks of both files
        positions = [(name, at) for name in names for at in _outside_chunks(bases[name])]
        index = (k * len(positions) * 8) // max(count, 1)
        (name, at), bit = positions[index // 8], index % 8
        data = bytearray(bases[name].data)
        data[at] ^= 1 << bit
        return Mutant(mutant_id, kind, name, f"bit {bit} of byte {at} ({where(bases[name], at)})"), bytes(data)
    if kind == "payload":
        base = bases["none"]
        start, end, topic, index, t, t_next, chunk = base.payloads[int(rng.integers(len(base.payloads)))]
        at, bit = int(rng.integers(start, end)), int(rng.integers(8))
        data = bytearray(base.data)
        data[at] ^= 1 << bit
        _recrc(data, base, chunk)
        what = f"bit {bit} of payload byte {at - start} of {topic} message {index} (file byte {at}), CRCs recomputed"
        return Mutant(mutant_id, kind, "none", what, (_role(topic), topic, index, t, t_next)), bytes(data)
    name = names[int(rng.integers(len(names)))]
    base = bases[name]
    data = bytearray(base.data)
    if kind == "flip":
        spots = sorted(int(x) for x in rng.choice(len(data), size=int(rng.integers(1, 5)), replace=False))
        for at in spots:
            data[at] ^= int(rng.integers(1, 256))
        places = sorted({where(base, at) for at in spots})
        return Mutant(mutant_id, kind, name, f"bytes {spots} XORed ({'; '.join(places)})"), bytes(data)
    if kind == "truncate":
        cut = int(rng.integers(0, len(data)))
        return Mutant(mutant_id, kind, name, f"cut at byte {cut} of {len(data)}"), bytes(data[:cut])
    if kind == "duplicate_chunk":
        c = int(rng.integers(len(base.chunks)))
        (start, _), (_, index_end) = base.chunks[c], base.indexes[c]
        copy = data[start:index_end]
        insert_at = index_end if rng.integers(2) else base.data_end
        label = "after itself" if insert_at == index_end else "before DataEnd"
        return Mutant(mutant_id, kind, name, f"chunk {c} (bytes {start}..{index_end}) copied {label}"), bytes(
            data[:insert_at] + copy + data[insert_at:]
        )
    raise ValueError(kind)


# ----------------------------------------------------------------------------- the worker


def _frames_of(path: Path, cfg):
    from pipeline.io.ingest import ingest

    return ingest([path], cfg)


def _compare(frames, reference, explain) -> tuple[str, str, tuple[str, ...]]:
    """("identical" | "explained" | "silent", what changed, the columns that changed)."""
    if frames.equals(reference):
        return "identical", "", ()
    if frames.schema != reference.schema or frames.height != reference.height:
        extra = tuple(sorted(set(frames.columns) ^ set(reference.columns)))
        return "silent", f"shape {frames.shape} vs {reference.shape}; columns differing {list(extra)}", extra or ("<shape>",)
    changed = {}
    for name in frames.columns:
        a, b = frames[name], reference[name]
        differs = (a != b).fill_null(True) & ~(a.is_null() & b.is_null())
        if differs.any():
            changed[name] = np.flatnonzero(differs.to_numpy())
    text = ", ".join(f"{name} at {len(rows)} tick(s) from {int(rows[0])}" for name, rows in changed.items())
    if explain is not None:
        role, topic, index, t, t_next = explain
        allowed = EXPLAINS.get(role, ())
        tick_ns = reference["t_s"].to_numpy() * 1e9  # the trial starts at 0 ns
        fine = all(name in allowed for name in changed)
        for rows in changed.values():
            fine &= bool((tick_ns[rows] >= t - 1).all())
            if role != "joints" and t_next >= 0:
                fine &= bool((tick_ns[rows] < t_next - 1).all())
        if fine:
            return "explained", f"{text} (the flipped {topic} message {index})", tuple(changed)
    return "silent", text, tuple(changed)


def _worker(conn, bases: dict[str, bytes], workdir: str) -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    from pipeline.core.config import DatasetConfig
    from pipeline.core.errors import PipelineError

    cfg = DatasetConfig.from_dict("fuzz", DATASET)
    folder = Path(workdir)
    reference = {}
    for name, data in bases.items():
        path = folder / f"reference_{name}.mcap"
        path.write_bytes(data)
        reference[name] = _frames_of(path, cfg)
    conn.send("ready")
    path = folder / "mutant.mcap"
    while True:
        task = conn.recv()
        if task is None:
            return
        base, data, explain = task
        path.write_bytes(data)
        try:
            frames = _frames_of(path, cfg)
        except PipelineError as exc:
            message = str(exc)
            conn.send(("refused", message.replace(str(path), "<mutant>"), ()))
            continue
        except Exception as exc:  # noqa: BLE001 - what escapes is what this harness looks for
            where = traceback.extract_tb(exc.__traceback__)[-1]
            conn.send(("escaped", f"{type(exc).__name__}: {str(exc)[:200]} ({Path(where.filename).name}:{where.lineno})", ()))
            continue
        conn.send(_compare(frames, reference[base], explain))


class Runner:
    """One worker process (spawned: polars must not be forked) that ingests mutants one at a time."""

    def __init__(self, bases: dict[str, Base], workdir: Path, timeout: float):
        self._bases = {name: b.data for name, b in bases.items()}
        self._workdir, self._timeout = workdir, timeout
        self._context = multiprocessing.get_context("spawn")
        self._process = None
        self.restarts = 0

    def _start(self) -> None:
        ours, theirs = self._context.Pipe()
        self._process = self._context.Process(target=_worker, args=(theirs, self._bases, str(self._workdir)), daemon=True)
        self._process.start()
        theirs.close()
        self._conn = ours
        if not self._conn.poll(120) or self._conn.recv() != "ready":
            raise RuntimeError("fuzz worker did not start")

    def run(self, base: str, data: bytes, explain) -> tuple[str, str, tuple[str, ...]]:
        if self._process is None or not self._process.is_alive():
            if self._process is not None:
                self.restarts += 1
            self._start()
        self._conn.send((base, data, explain))
        if self._conn.poll(self._timeout):
            try:
                return self._conn.recv()
            except EOFError:
                pass
        code = self._process.exitcode
        self._stop()
        if code is None:
            return "hang", f"no answer in {self._timeout:g} s", ()
        return "escaped", f"worker died (exit code {code})", ()

    def _stop(self) -> None:
        if self._process is not None:
            if self._process.is_alive():
                self._process.kill()  # our own worker, by its handle
            self._process.join()
            self._process = None

    def close(self) -> None:
        if self._process is not None and self._process.is_alive():
            self._conn.send(None)
            self._process.join(10)
        self._stop()


# ----------------------------------------------------------------------------- a run and its report


@dataclass
class Report:
    n: int
    seed: int
    counts: dict[str, Counter]  # kind -> outcome -> mutants
    by_base: dict[str, Counter]  # file -> outcome -> mutants
    details: dict[str, list[tuple[Mutant, str, tuple[str, ...]]]]  # outcome -> (mutant, what, changed columns)
    refusals: dict[str, Counter]  # kind -> refusal message shape -> mutants
    seconds: float = 0.0
    restarts: int = 0

    def of(self, outcome: str) -> list[tuple[Mutant, str, tuple[str, ...]]]:
        return self.details.get(outcome, [])

    def failures(self) -> list[tuple[Mutant, str, tuple[str, ...]]]:
        """What must not happen: an escape, a hang, a silent change in a file as the pipeline writes it, or in the
        file without a data section CRC a silent change of anything but metadata (there undetectable)."""
        from pipeline.io.ingest import _METADATA_COLUMNS

        metadata = set(_METADATA_COLUMNS) | {"trial_id"}
        bad = self.of("escaped") + self.of("hang")
        for m, what, columns in self.of("silent"):
            if m.base in WRITTEN or not all(c in metadata or c.startswith("meta_") for c in columns):
                bad.append((m, what, columns))
        return bad

    def table(self, by: str = "kind") -> str:
        counts, keys = (self.counts, KINDS) if by == "kind" else (self.by_base, BASES)
        head = [by, "mutants", *OUTCOMES]
        rows = [[key, sum(counts[key].values()), *(counts[key][o] for o in OUTCOMES)] for key in keys]
        rows.append(["total", sum(r[1] for r in rows), *(sum(r[2 + i] for r in rows) for i in range(len(OUTCOMES)))])
        widths = [max(len(str(x)) for x in column) for column in zip(head, *rows)]
        line = "| " + " | ".join(str(h).ljust(w) for h, w in zip(head, widths)) + " |"
        rule = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
        body = [
            "| " + " | ".join(str(x).rjust(w) if i else str(x).ljust(w) for i, (x, w) in enumerate(zip(r, widths))) + " |" for r in rows
        ]
        return "\n".join([line, rule, *body])

    def text(self, examples: int = 6) -> str:
        out = [
            f"{self.n} mutants, seed {self.seed}, {self.seconds:.0f} s, worker restarts {self.restarts}",
            "",
            self.table(),
            "",
            self.table("file"),
        ]
        if self.by_base["zstd_no_data_crc"]["silent"]:
            out += [
                "",
                "silent in zstd_no_data_crc: metadata changed in a file without a data section CRC, where a valid "
                "value flipped into another valid one cannot be detected (the pipeline's files have the CRC)",
            ]
        out += ["", f"failures (escaped, hung, or silent where it must not be): {len(self.failures())}"]
        for outcome in ("silent", "escaped", "hang", "explained", "identical"):
            items = self.of(outcome)
            if items:
                out += ["", f"{outcome} ({len(items)}):"]
                shown = Counter(re.sub(r"\d+", "N", what) for _, what, _ in items) if outcome == "explained" else None
                if shown:
                    out += [f"  {k}  x{v}" for k, v in shown.most_common(examples)]
                else:
                    out += [f"  #{m.id} {m.kind}/{m.base}: {m.what}: {what}" for m, what, _ in items[: examples * 4]]
        out += ["", "most frequent refusals per kind (numbers as N):"]
        for kind in KINDS:
            for message, k in self.refusals[kind].most_common(examples // 2):
                out.append(f"  {kind}: x{k}  {message}")
        return "\n".join(out)


def _shape(message: str) -> str:
    message = message.replace("<mutant>: ", "")
    message = re.sub(r"0x[0-9a-f]{8}", "0x…", message)
    return re.sub(r"\d+", "N", message)[:150]


def run(n: int, seed: int, workdir: Path, timeout: float = 10.0, progress=None) -> Report:
    """Make ``n`` mutants and classify what the ingest does with each (see the module docstring)."""
    import time

    workdir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    bases = write_bases(workdir)
    runner = Runner(bases, workdir, timeout)
    jobs = plan(n, seed, bases)
    per_kind = Counter(kind for kind, _ in jobs)
    report = Report(
        n, seed, {kind: Counter() for kind in KINDS}, {base: Counter() for base in BASES}, {}, {kind: Counter() for kind in KINDS}
    )
    try:
        for mutant_id, (kind, k) in enumerate(jobs):
            mutant, data = make_mutant(mutant_id, kind, k, per_kind[kind], seed, bases)
            outcome, what, columns = runner.run(mutant.base, data, mutant.explain)
            report.counts[kind][outcome] += 1
            report.by_base[mutant.base][outcome] += 1
            report.details.setdefault(outcome, []).append((mutant, what, columns))
            if outcome == "refused":
                report.refusals[kind][_shape(what)] += 1
            if progress and (mutant_id + 1) % 1000 == 0:
                progress(f"{mutant_id + 1}/{len(jobs)} mutants, {time.perf_counter() - started:.0f} s")
    finally:
        runner.close()
    report.seconds = time.perf_counter() - started
    report.restarts = runner.restarts
    return report


def mutant_bytes(mutant_id: int, n: int, seed: int, workdir: Path) -> tuple[Mutant, bytes]:
    """Mutant ``mutant_id`` of a run of ``n`` (to reproduce one outside the harness)."""
    bases = write_bases(workdir)
    jobs = plan(n, seed, bases)
    per_kind = Counter(kind for kind, _ in jobs)
    kind, k = jobs[mutant_id]
    return make_mutant(mutant_id, kind, k, per_kind[kind], seed, bases)


if __name__ == "__main__":  # pragma: no cover
    sys.exit("run tests/fuzz/run.py")
