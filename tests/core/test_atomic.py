"""Atomic outputs: complete or absent, and with the mode of an ordinary new file."""

from __future__ import annotations

import os
import stat

import pytest

from pipeline.core.atomic import atomic_path, write_bytes_atomic


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_written_files_get_the_umask_mode(tmp_path, umask):
    previous = os.umask(umask)
    try:
        write_bytes_atomic(tmp_path / "out" / "table.md", b"x")
        plain = tmp_path / "plain"
        plain.write_bytes(b"x")
    finally:
        os.umask(previous)
    mode = stat.S_IMODE((tmp_path / "out" / "table.md").stat().st_mode)
    assert mode == 0o666 & ~umask == stat.S_IMODE(plain.stat().st_mode)


def test_a_failed_write_leaves_nothing(tmp_path):
    target = tmp_path / "frames.parquet"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("writer died")
    assert list(tmp_path.iterdir()) == []
