"""The verbs that judge the recognizers: the offline replay over frames, the per-trial metrics,
latencies and tests between methods, the thesis' claims held against this run, and the evaluation's
tables (thesis Tables 5–7, 9–11, 13–24; a recorded log's replay); :mod:`pipeline.recognize.replay`,
:mod:`pipeline.evaluation` and :mod:`pipeline.report.eval_tables` do the work."""

from __future__ import annotations

from pathlib import Path

from pipeline.cli import add_recognizer_args, add_split_args, all_or_nothing, pairs, recognizer_setup, split_trials_of, verb
from pipeline.core.catalog import METHOD_ORDER


def _replay_args(p):
    p.add_argument("--frames", nargs="+", required=True)
    p.add_argument("--methods", nargs="+", required=True, choices=METHOD_ORDER)
    p.add_argument("--output", nargs="+", required=True, help="predictions.parquet: one for all --frames, or one per --frames file")
    add_recognizer_args(p)
    add_split_args(p, "test")


@verb("replay", "run recognizers offline over frames → per-tick predictions", _replay_args)
def _replay(args):
    from pipeline.recognize.factory import recognizers_for
    from pipeline.recognize.replay import run_replay

    rec_cfg, switchfunc = recognizer_setup(args)
    recognizers = recognizers_for(args.methods, args.models_root, rec_cfg, switchfunc)
    units = [(args.frames, args.output[0])] if len(args.output) == 1 else [([f], o) for f, o in pairs(args, "frames", "output")]
    trials = split_trials_of(args)

    def one(i: int) -> None:
        frames, output = units[i]
        predictions = run_replay(frames, output, recognizers, trials)
        print(f"{output}: {predictions.height} decisions")

    all_or_nothing([Path(output) for _, output in units], one)


def _evaluate_args(p):
    p.add_argument("--predictions", nargs="+", required=True)
    p.add_argument("--frames", nargs="+", required=True)
    p.add_argument("--metrics", required=True)
    p.add_argument("--latencies", required=True)
    p.add_argument("--tests", required=True)
    p.add_argument("--hold-s", type=float, default=0.2, help="how long a decision must hold to count as detected (s)")
    p.add_argument("--alpha", type=float, default=0.05)


@verb(
    "evaluate",
    "per-trial metrics (with how each trial ended), intent changes with detection latencies, and tests "
    "between methods on the completed trials (Welch, paired t, Wilcoxon; Holm per metric)",
    _evaluate_args,
)
def _evaluate(args):
    from pipeline.evaluation.evaluate import run_evaluate

    metrics = run_evaluate(args.predictions, args.frames, args.metrics, args.latencies, args.tests, args.hold_s, args.alpha)
    print(f"{args.metrics}: {metrics.height} (method, trial) rows")


def _eval_tables_args(p):
    p.add_argument("--out-dir", required=True)
    for name in ("closed-metrics", "closed-latencies", "closed-tests", "fixed-metrics", "fixed-tests"):
        p.add_argument(f"--{name}", required=True)
    p.add_argument("--speed-frames", nargs="+", required=True, help="frames of the trials whose speeds Table 21 reports")
    p.add_argument("--switchfunc", help="SwitchFunc parameters (JSON from fit-switchfunc), stated in the notes of its tables")
    p.add_argument("--cv-variant", help="2HMMs_CV's selection.json (from train-variant), stated in the notes of its tables")


@verb("eval-tables", "write Tables 5–7, 9–11, 13–24, the tests between methods and latencies", _eval_tables_args)
def _eval_tables(args):
    from pipeline.report.eval_tables import run_tables

    paths = run_tables(
        args.out_dir,
        args.closed_metrics,
        args.closed_latencies,
        args.closed_tests,
        args.fixed_metrics,
        args.fixed_tests,
        args.speed_frames,
        args.switchfunc,
        args.cv_variant,
    )
    print(f"{args.out_dir}: {len(paths)} files")


def _findings_args(p):
    p.add_argument("--out-dir", required=True, help="folder receiving table_findings and table_findings_claims")
    for name, what in (
        ("closed-metrics", "closed_loop_metrics.parquet"),
        ("closed-tests", "closed_loop_tests.parquet"),
        ("fixed-metrics", "fixed_metrics.parquet"),
        ("fixed-tests", "fixed_tests.parquet"),
    ):
        p.add_argument(f"--{name}", required=True, help=f"the evaluation's {what} (pipeline evaluate)")
    p.add_argument("--switchfunc", help="SwitchFunc's params.json: its |F| fit and thresholds, said beside its findings")
    p.add_argument("--real-cells", nargs="*", default=[], help="cell.json files of Table 8 on the real kuka2016 windows")
    p.add_argument("--real-predictions", help="the real log's replay (processed/<dataset>/eval/predictions.parquet)")
    p.add_argument("--real-name", default="kuka2016", help="the real dataset's name, as the rows say it")


@verb("findings", "hold every claim the thesis' chapters 4–5 test against this run: a verdict per comparison and per claim", _findings_args)
def _findings(args):
    from pipeline.evaluation.findings import run_findings

    paths = run_findings(
        args.out_dir,
        args.closed_metrics,
        args.closed_tests,
        args.fixed_metrics,
        args.fixed_tests,
        args.switchfunc,
        args.real_cells,
        args.real_predictions,
        args.real_name,
    )
    print(" ".join(str(p) for p in paths))


@verb(
    "replay-table",
    "table of an open-loop replay: switches, agreement with recorded decisions",
    lambda p: (
        p.add_argument("--predictions", required=True),
        p.add_argument("--out-dir", required=True),
        p.add_argument("--dataset", required=True),
    ),
)
def _replay_table(args):
    from pipeline.report.eval_tables import run_replay_agreement_table

    print(" ".join(str(p) for p in run_replay_agreement_table(args.predictions, args.out_dir, args.dataset)))
