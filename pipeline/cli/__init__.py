"""``pipeline <verb>``: one verb per stage; Snakemake rules call these and hold no logic.

Bad input ends in one line on stderr (``error: <file>: <field>: <problem>``) and exit code 2;
a traceback means a bug.

A verb parses its arguments, calls one function of the stage it runs and prints one line of what
that wrote; the work is in the stage modules. This module holds the verb registry
(:func:`verb`), the argument helpers the verbs share, :func:`build_parser` and :func:`main` (the
``pipeline`` console script). The verbs are in one module per layer they drive:

- :mod:`pipeline.cli.data`: import, ingest, segment and simulate (io, sim);
- :mod:`pipeline.cli.models`: the selection grids, SwitchFunc's fit and the chosen variant (models, recognize);
- :mod:`pipeline.cli.evaluation`: replay, evaluation, findings and their tables (recognize, evaluation);
- :mod:`pipeline.cli.report`: figures, Rerun recordings, the report page, the recorded datasets' tables (report);
- :mod:`pipeline.cli.studies`: identification, validation, calibration, variants, cross-subject, seeds,
  and the Snakefile's onerror handler (studies, failures).
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable
from pathlib import Path

from pipeline import __version__
from pipeline.core.atomic import outputs_or_nothing
from pipeline.core.config import DatasetConfig, SegmentConfig, load_json_arg
from pipeline.core.errors import PipelineError

VERBS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], None]]] = {}


def verb(name: str, help: str, arguments: Callable[[argparse.ArgumentParser], None]):
    """Register the decorated function as ``pipeline <name>``, its options added by ``arguments``."""

    def register(fn):
        VERBS[name] = (help, arguments, fn)
        return fn

    return register


# --- the options the verbs share, and what they give ---------------------------------------------------


def dataset_config(args) -> DatasetConfig:
    return DatasetConfig.from_dict(args.dataset, load_json_arg(args.dataset_config, "--dataset-config"))


def segment_config(args) -> SegmentConfig:
    return SegmentConfig.with_window(load_json_arg(args.segment_config, "--segment-config"), args.seed, getattr(args, "window", None))


def hmm_config(args):
    from pipeline.models.hmm import HmmTrainingConfig

    return HmmTrainingConfig.from_dict(load_json_arg(args.hmm_config, "--hmm-config"), args.seed)


def recognizer_setup(args):
    """The ``recognizers:`` section and SwitchFunc's parameters (its file, or the thesis' values)."""
    from pipeline.recognize.factory import THESIS_SWITCHFUNC, RecognizerConfig, read_switchfunc

    cfg = RecognizerConfig.from_dict(load_json_arg(args.recognizer_config, "--recognizer-config"))
    return cfg, (THESIS_SWITCHFUNC if args.switchfunc_thesis else read_switchfunc(args.switchfunc))


def split_trials_of(args):
    """The trials of ``--split`` of ``--split-of`` (None without ``--split-of``: every trial)."""
    from pipeline.io.sequences import split_trials

    return split_trials(args.split_of, args.split) if args.split_of else None


def add_dataset_args(p):
    p.add_argument("--dataset", required=True, help="dataset name (key under datasets:)")
    p.add_argument("--dataset-config", required=True, help="that dataset's config section as JSON")


def add_segment_args(p):
    p.add_argument("--segment-config", required=True, help="the segment: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")
    p.add_argument("--window", type=int, help="override segment.window (and a default stride)")


def add_recognizer_args(p):
    p.add_argument("--recognizer-config", default="{}", help="the recognizers: config section as JSON")
    p.add_argument("--models-root", required=True, help="folder holding <method>/ model folders")
    sf = p.add_mutually_exclusive_group(required=True)
    sf.add_argument("--switchfunc", help="SwitchFunc parameters (JSON from fit-switchfunc)")
    sf.add_argument("--switchfunc-thesis", action="store_true", help="the thesis' f0 = 6.47 N, δ = 5.33 N")


def add_split_args(p, default: str) -> None:
    p.add_argument("--split-of", help="a sequences.parquet: keep only the trials of its --split (the segment stage splits per trial)")
    p.add_argument("--split", choices=("train", "test"), default=default, help=f"which split of --split-of (default {default})")


# --- several units of work in one call ------------------------------------------------------------------


def pairs(args, first: str, second: str) -> list[tuple]:
    """Zip two list options given once each per unit of work (``--a x1 x2 --b y1 y2``)."""
    a, b = getattr(args, first), getattr(args, second)
    if len(a) != len(b):
        flag = "--" + second.replace("_", "-")
        raise PipelineError("command line", flag, f"expected one per --{first.replace('_', '-')} ({len(a)}), got {len(b)}")
    return list(zip(a, b))


def once_or_each(args, names: tuple[str, ...], per: str) -> dict[str, list]:
    """List options each given once (shared) or once per value of ``per`` (one unit of work each), as
    lists as long as ``per``'s; an option not given is a list of None."""
    n = len(getattr(args, per))
    columns = {}
    for name in names:
        values = getattr(args, name)
        if values is None:
            columns[name] = [None] * n
        elif len(values) in (1, n):
            columns[name] = values * n if len(values) == 1 else values
        else:
            raise PipelineError(
                "command line",
                "--" + name.replace("_", "-"),
                f"expected 1 or {n} values (one per --{per.replace('_', '-')}), got {len(values)}",
            )
    return columns


def all_or_nothing(outputs: list[Path], work: Callable[[int], None]) -> None:
    """``work(i)`` for each output, all or nothing (:func:`pipeline.core.atomic.outputs_or_nothing`)."""
    with outputs_or_nothing(outputs):
        for i in range(len(outputs)):
            work(i)


# --- the command line -----------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pipeline", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"pipeline {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress (INFO)")
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for name, (help, arguments, fn) in VERBS.items():  # grouped by the layer they drive (the modules' order below)
        p = sub.add_parser(name, help=help, description=help)
        arguments(p)
        p.set_defaults(func=fn)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        args.func(args)
    except PipelineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"error: {exc.filename}: file not found", file=sys.stderr)
        return 2
    except (FileExistsError, NotADirectoryError) as exc:
        # an --output under a path that is a file: the folder for it cannot be made
        print(f"error: {exc.filename}: expected a folder (for an output file), found a file", file=sys.stderr)
        return 2
    except (IsADirectoryError, PermissionError) as exc:
        print(f"error: {exc.filename}: {exc.strerror.lower() if exc.strerror else type(exc).__name__}", file=sys.stderr)
        return 2
    return 0


# The verb modules register their verbs with the names above when imported; importing them here, after
# those names exist, makes ``import pipeline.cli`` (or any of its modules) register every verb.
from pipeline.cli import data, evaluation, models, report, studies  # noqa: E402, F401
