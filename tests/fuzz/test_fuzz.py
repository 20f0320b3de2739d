"""A bounded fuzz run of the ingest (tests/fuzz/harness.py; the full run: tests/fuzz/run.py --n 10000)."""

from __future__ import annotations

import harness

from pipeline.io.ingest import _METADATA_COLUMNS


def test_no_damage_is_accepted_silently_and_nothing_else_escapes(tmp_path, seed):
    report = harness.run(n=400, seed=seed, workdir=tmp_path, timeout=30.0)
    print(report.text())
    assert report.of("escaped") == [] and report.of("hang") == []
    for kind in harness.KINDS:
        assert sum(report.counts[kind].values()) > 0, kind
    # Files as the pipeline writes them: every accepted mutant gives the original frames or the change its
    # (consistently rewritten) payload explains; no label or metadata changes.
    silent = [(m.id, m.kind, m.base, m.what, what) for m, what, _ in report.of("silent") if m.base in harness.WRITTEN]
    assert silent == []
    assert report.counts["payload"]["explained"] > 0 and report.counts["payload"]["refused"] > 0
    for kind in ("truncate", "duplicate_chunk"):
        assert report.counts[kind]["refused"] == sum(report.counts[kind].values()), kind
    # A file without a data section CRC: what the structure checks cannot tell from the truth is a metadata value
    # flipped into another valid one; nothing else.
    metadata = set(_METADATA_COLUMNS) | {"trial_id"}
    for m, what, columns in report.of("silent"):
        assert m.base == "zstd_no_data_crc" and all(c in metadata or c.startswith("meta_") for c in columns), (m, what)
    assert report.failures() == []
