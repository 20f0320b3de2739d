"""The verbs that make the recognizers' models: the HMM selection grids (train, select, tabulate;
thesis Tables 4, 8, 12), SwitchFunc's thresholds (thesis eqs. 24–26) and the variant select-variants
chose (2HMMs_CV); :mod:`pipeline.models`, :mod:`pipeline.recognize.factory`,
:mod:`pipeline.report.grid_tables` and :mod:`pipeline.studies.train_variant` do the work."""

from __future__ import annotations

from pathlib import Path

from pipeline.cli import add_split_args, hmm_config, split_trials_of, verb
from pipeline.core.atomic import outputs_or_nothing
from pipeline.core.catalog import CV_METHOD, HMM_METHODS, METHODS


def _train_grid_args(p):
    p.add_argument("--sequences", required=True, help="sequences.parquet (for Table 4: the file of this length)")
    p.add_argument("--out-root", required=True, help="folder receiving states_<n>/cell.json and model files")
    p.add_argument("--method", required=True, choices=list(HMM_METHODS))
    p.add_argument("--column", required=True, help="grid column: window length (Tables 4, 8) or robot mode (Table 12)")
    p.add_argument("--states", type=int, nargs="+", required=True, help="numbers of states to train")
    p.add_argument("--hmm-config", required=True, help="the hmm: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")


@verb("train-grid", "train and score the HMM pairs of one selection-grid column (one cell per number of states)", _train_grid_args)
def _train_grid(args):
    from pipeline.models.grid import run_cells

    cells = run_cells(
        Path(args.sequences), Path(args.out_root), method=args.method, column=args.column, states=args.states, config=hmm_config(args)
    )
    print(f"{args.out_root}: {len(cells)} cell(s)")


def _select_args(p):
    p.add_argument("--cells", nargs="+", required=True, help="every cell.json of the method's grid")
    p.add_argument("--out-dir", required=True, help="processed/<dataset>/models/<method>")
    p.add_argument("--rule", default="best_accuracy_fewest_states")
    p.add_argument("--per-column", action="store_true", help="select per column (4HMMs: per robot mode)")


@verb("select-models", "pick a method's model(s) from its grid and install them", _select_args)
def _select_models(args):
    from pipeline.models.selection import run_select

    print(run_select([Path(c) for c in args.cells], Path(args.out_dir), rule=args.rule, per_column=args.per_column))


def _grid_table_args(p):
    p.add_argument("--cells", nargs="+", required=True)
    p.add_argument("--table", type=int, required=True, choices=[4, 8, 12], help="thesis table number")
    p.add_argument("--out-stem", required=True, help="reports/tables/table_NN_<slug>[_variant]")
    p.add_argument("--selection", help="the method's selection.json")
    p.add_argument("--note", action="append", default=[], help="a note line under the table")


@verb("grid-table", "write a model-selection grid as Markdown, LaTeX and CSV", _grid_table_args)
def _grid_table(args):
    from pipeline.report.grid_tables import THESIS_GRID_TABLES, run_table

    paths = run_table(
        [Path(c) for c in args.cells],
        Path(args.out_stem),
        spec=THESIS_GRID_TABLES[args.table],
        selection=Path(args.selection) if args.selection else None,
        notes=args.note,
    )
    print(" ".join(str(p) for p in paths))


@verb(
    "fit-switchfunc",
    "f0 = μ − σ/2 and δ = σ of F = sqrt(fx² + fy²) over the labelled ticks of the frames (thesis eqs. 24–26)",
    lambda p: (
        p.add_argument(
            "--frames",
            nargs="+",
            required=True,
            help="processed/sim/<campaign>/frames.parquet of the campaigns to fit on (recorded by folder name)",
        ),
        p.add_argument("--output", required=True),
        add_split_args(p, "train"),
    ),
)
def _fit_switchfunc(args):
    from pipeline.recognize.factory import run_fit_switchfunc

    params = run_fit_switchfunc(args.frames, args.output, split_trials_of(args))
    print(f"{args.output}: mu={params.mu:.3f} N, sigma={params.sigma:.3f} N, f0={params.f0:.3f} N, delta={params.delta:.3f} N")


def _train_variant_args(p):
    p.add_argument("--variants", required=True, help="processed/kuka2016/variants.json (from select-variants)")
    p.add_argument("--sequences", required=True, help="sequences.parquet whose train split the variant is fitted on")
    p.add_argument("--out-dir", required=True, help="models folder: rotation.json, translation.json, rule.json, selection.json")
    p.add_argument("--hmm-config", required=True, help="the hmm: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")


@verb(
    "train-variant",
    "the variant select-variants chose (2HMMs_CV), fitted on a dataset's train split → its model files and decision rule",
    _train_variant_args,
)
def _train_variant(args):
    from pipeline.studies.train_variant import run_train_variant

    out = Path(args.out_dir)
    with outputs_or_nothing([out / name for name in METHODS[CV_METHOD].model_files]):
        summary = run_train_variant(args.variants, args.sequences, out, hmm_config(args))
    accuracy = summary["test_accuracy"]
    print(
        f"{out}: {summary['method']} = {summary['variant']} on {args.sequences}; test split "
        + ("–" if accuracy is None else f"{100 * accuracy:.1f} %")
    )
