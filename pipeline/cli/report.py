"""The verbs that show the results: the thesis' figures and the selection heatmaps, Rerun recordings
of trials, ``reports/report.html`` (in the order of the thesis' chapter 4) and a recorded dataset's
replay tables; :mod:`pipeline.report` does the work."""

from __future__ import annotations

from pathlib import Path

from pipeline.cli import add_split_args, all_or_nothing, dataset_config, once_or_each, split_trials_of, verb
from pipeline.core.config import load_json_arg


def _recorded_tables_args(p):
    p.add_argument("--metrics", required=True, help="processed/<dataset>/eval/<source>/metrics.parquet (pipeline evaluate)")
    p.add_argument("--latencies", required=True, help="the same evaluation's latencies.parquet")
    p.add_argument("--tests", required=True, help="the same evaluation's tests.parquet")
    p.add_argument("--out-dir", required=True)
    p.add_argument("--dataset", required=True)
    p.add_argument("--source", required=True, choices=("own", "sim"), help="whose models: the dataset's own or the simulation's")


@verb(
    "recorded-tables",
    "tables of a labelled recorded dataset replayed through the methods: accuracy, switches, tests between methods, detection latency",
    _recorded_tables_args,
)
def _recorded_tables(args):
    from pipeline.report.eval_tables import run_recorded_tables

    print(" ".join(str(p) for p in run_recorded_tables(args.metrics, args.latencies, args.tests, args.out_dir, args.dataset, args.source)))


def _record_args(p):
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--mcaps", nargs="+", help="MCAP trial files")
    source.add_argument("--mcap-dir", nargs="+", help="folders: every *.mcap in each")
    p.add_argument("--frames", nargs="+", required=True)
    p.add_argument("--predictions", nargs="+", help="predictions.parquet (decisions and likelihoods of --method)")
    p.add_argument("--method", nargs="+", help="the method whose decisions are shown")
    p.add_argument("--out-dir", nargs="+", required=True, help="one <trial_id>.rrd per trial goes here")
    p.add_argument("--dataset-config", help="the dataset's config section as JSON: its topic names (default: the contract's)")
    p.add_argument("--dataset", default="recorded", help="the dataset's name (for messages)")
    add_split_args(p, "test")


@verb(
    "record",
    "write Rerun recordings (.rrd, with a default blueprint) of trials; several --out-dir make "
    "several sets, each other option given once (shared) or once per --out-dir",
    _record_args,
)
def _record(args):
    from pipeline.io.recorded import mcap_files
    from pipeline.report.recording import run

    columns = once_or_each(args, ("mcap_dir", "frames", "predictions", "method"), "out_dir")
    dataset = dataset_config(args) if args.dataset_config else None
    trials = split_trials_of(args)

    def one(i: int) -> None:
        mcaps = mcap_files(args.mcaps, columns["mcap_dir"][i], trials)
        paths = run(mcaps, columns["frames"][i], columns["predictions"][i], args.out_dir[i], columns["method"][i], dataset)
        print(f"{args.out_dir[i]}: {len(paths)} recording(s)")

    all_or_nothing([Path(d) for d in args.out_dir], one)


def _figures_args(p):
    p.add_argument("--out-dir", required=True)
    many = {"nargs": "+", "type": Path}
    p.add_argument("--frames", required=True, help="closed-loop frames of the method shown in Figs. 29–31 (4HMMs)", **many)
    p.add_argument("--predictions", required=True, help="that method's closed-loop predictions", **many)
    p.add_argument("--metrics", required=True, help="closed-loop and fixed-mode trial metrics", **many)
    p.add_argument("--fast-slow-frames", default=[], **{**many, "nargs": "*"})
    p.add_argument("--fast-slow-predictions", default=[], **{**many, "nargs": "*"})
    p.add_argument("--latencies", default=[], **{**many, "nargs": "*"})
    p.add_argument("--welch", type=Path)
    p.add_argument("--welch-fast-slow", type=Path)
    for number in (4, 8, 12):
        p.add_argument(f"--grid-{number}", default=[], help=f"cell.json files of Table {number}", **{**many, "nargs": "*"})
        p.add_argument(f"--selection-{number}", type=Path, help=f"selection.json of Table {number}'s method")
    p.add_argument("--grid-real", default=[], help="cell.json files of Table 8 on a real dataset", **{**many, "nargs": "*"})
    p.add_argument("--selection-real", type=Path, help="that grid's selection.json")
    p.add_argument("--real-name", default="kuka2016", help="the real dataset's name (the heatmap's suffix)")


@verb("figures", "draw Figures 29–35, the selection heatmaps and the latency distributions (PNG + SVG)", _figures_args)
def _figures(args):
    from pipeline.report.figures import run_figures

    grids = {n: getattr(args, f"grid_{n}") for n in (4, 8, 12) if getattr(args, f"grid_{n}")}
    selections = {n: [getattr(args, f"selection_{n}")] for n in (4, 8, 12) if getattr(args, f"selection_{n}")}
    paths = run_figures(
        Path(args.out_dir),
        frames=args.frames,
        predictions=args.predictions,
        metrics=args.metrics,
        fast_slow_frames=args.fast_slow_frames,
        fast_slow_predictions=args.fast_slow_predictions,
        latencies=args.latencies,
        welch=args.welch,
        welch_fast_slow=args.welch_fast_slow,
        grids=grids,
        selections=selections,
        grid_real=args.grid_real,
        selection_real=args.selection_real,
        real_name=args.real_name,
    )
    print(f"{args.out_dir}: {len(paths)} files")


def _report_args(p):
    p.add_argument("--output", required=True, help="reports/report.html")
    p.add_argument("--tables-dir", required=True)
    p.add_argument("--figures-dir", required=True)
    p.add_argument("--rerun-dir", required=True)
    p.add_argument("--config-json", required=True, help="the whole workflow config as JSON (hashed into the page)")
    p.add_argument("--real-frames", help="frames of the real recording, whose start date the page names")
    p.add_argument("--reference", help="the kuka2016 dataset the simulation is held against (its real-data section)")
    p.add_argument("--data-files", nargs="*", default=[], type=Path, help="raw inputs whose hashes the page lists")


@verb("report", "write reports/report.html: one self-contained page in the order of the thesis' chapter 4", _report_args)
def _report(args):
    from pipeline.core.config import config_hash
    from pipeline.report.report import data_date_text, run_report
    from pipeline.report.report_items import expected_items, suffixed_datasets
    from pipeline.sim.config import sim_config_from_dict

    config = load_json_arg(args.config_json, "--config-json")
    sim_cfg = sim_config_from_dict(config.get("sim", {}))
    date, datasets = data_date_text(config, sim_cfg, args.real_frames, args.reference), suffixed_datasets(config)
    out = run_report(
        Path(args.output),
        Path(args.tables_dir),
        Path(args.figures_dir),
        Path(args.rerun_dir),
        expected=expected_items(config, args.reference),
        config_hash=config_hash(config),
        data_date=date,
        sim=sim_cfg,
        data_files=args.data_files,
        datasets=datasets,
    )
    print(out)
