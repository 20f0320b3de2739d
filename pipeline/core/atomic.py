"""Atomic outputs: write beside the target, rename over it only when complete.

No reader ever sees half a file, and a failure leaves no partial output. Kept free of heavy
imports so that robot-side code (model loading) can use it too.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s folder; rename it over ``path`` only if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        # mkstemp makes the file 0600; give it the mode any new file gets (0644 under umask 022).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


@contextlib.contextmanager
def outputs_or_nothing(outputs: list[Path]) -> Iterator[None]:
    """On an error inside the block, remove those of ``outputs`` (files or folders) the block made, then
    re-raise: one job that writes several outputs (a method's three campaigns) must not leave the first
    behind as if complete when a later one fails."""
    import shutil

    existed = [Path(o).exists() for o in outputs]
    try:
        yield
    except BaseException:
        for output, was_there in zip(map(Path, outputs), existed):
            if was_there:
                continue
            if output.is_dir():
                shutil.rmtree(output, ignore_errors=True)
            elif output.exists():
                output.unlink()
        raise
