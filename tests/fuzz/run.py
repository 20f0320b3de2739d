"""Fuzz the ingest with seeded mutants of a small trial; print a table of outcomes per kind of mutant.

    python tests/fuzz/run.py --n 10000            # the full run (a few minutes on 2 cores)
    python tests/fuzz/run.py --n 10000 --mutant 1234 --write m.mcap   # reproduce one mutant

What the kinds and outcomes mean: tests/fuzz/harness.py. Exit code 1 if any mutant escaped with
another exception than the project's own error, hung, or was accepted with a change the mutation
does not explain (a silent change) in a file as the pipeline writes it (in the file without a data
section CRC, a metadata value flipped into another valid one is undetectable and only reported).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import harness  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000, help="number of mutants")
    parser.add_argument("--seed", type=int, default=15)
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per mutant before it counts as a hang")
    parser.add_argument("--workdir", type=Path, help="where the files go (default: a temporary folder)")
    parser.add_argument("--mutant", type=int, help="only write this mutant (see --write)")
    parser.add_argument("--write", type=Path, help="with --mutant: the file to write it to")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        workdir = args.workdir or Path(tmp)
        if args.mutant is not None:
            mutant, data = harness.mutant_bytes(args.mutant, args.n, args.seed, workdir)
            print(f"#{mutant.id} {mutant.kind}/{mutant.base}: {mutant.what}")
            if args.write:
                args.write.write_bytes(data)
            return 0
        report = harness.run(args.n, args.seed, workdir, args.timeout, progress=lambda s: print(s, file=sys.stderr, flush=True))
    print(report.text())
    return 1 if report.failures() else 0


if __name__ == "__main__":
    sys.exit(main())
