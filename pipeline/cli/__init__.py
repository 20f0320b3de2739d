"""``pipeline <verb>``: one verb per stage; Snakemake rules call these and hold no logic.

Bad input ends in one line on stderr (``error: <file>: <field>: <problem>``) and exit code 2;
a traceback means a bug.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Callable
from pathlib import Path

from pipeline import __version__
from pipeline.core.atomic import outputs_or_nothing
from pipeline.core.catalog import CV_METHOD, HMM_METHODS, METHOD_ORDER, METHODS
from pipeline.core.config import DatasetConfig, SegmentConfig, load_json_arg
from pipeline.core.errors import ConfigError, PipelineError

VERBS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], None]]] = {}


def verb(name: str, help: str, arguments: Callable[[argparse.ArgumentParser], None]):
    def register(fn):
        VERBS[name] = (help, arguments, fn)
        return fn
    return register


def _dataset(args) -> DatasetConfig:
    return DatasetConfig.from_dict(args.dataset, load_json_arg(args.dataset_config, "--dataset-config"))


def _segment(args) -> SegmentConfig:
    return SegmentConfig.with_window(load_json_arg(args.segment_config, "--segment-config"), args.seed,
                                     getattr(args, "window", None))


def _pairs(args, first: str, second: str) -> list[tuple]:
    """Zip two list options given once each per unit of work (``--a x1 x2 --b y1 y2``)."""
    a, b = getattr(args, first), getattr(args, second)
    if len(a) != len(b):
        flag = "--" + second.replace("_", "-")
        raise PipelineError("command line", flag, f"expected one per --{first.replace('_', '-')} ({len(a)}), got {len(b)}")
    return list(zip(a, b))


def _all_or_nothing(outputs: list[Path], work: Callable[[int], None]) -> None:
    """``work(i)`` for each output, all or nothing (:func:`pipeline.core.atomic.outputs_or_nothing`)."""
    with outputs_or_nothing(outputs):
        for i in range(len(outputs)):
            work(i)


def _dataset_args(p):
    p.add_argument("--dataset", required=True, help="dataset name (key under datasets:)")
    p.add_argument("--dataset-config", required=True, help="that dataset's config section as JSON")


def _segment_args(p):
    p.add_argument("--segment-config", required=True, help="the segment: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")
    p.add_argument("--window", type=int, help="override segment.window (and a default stride)")


@verb("inspect", "print a JSON summary of an MCAP trial (topics, types, counts, metadata)",
      lambda p: p.add_argument("mcap", help="an MCAP trial file, or a rosbag2 folder (its storage file)"))
def _inspect(args):
    from pipeline.io.mcap_trial import describe
    from pipeline.io.recorded import bag_storage_files

    path = Path(args.mcap)
    if path.is_dir():  # a rosbag2 folder: its one storage file
        path = bag_storage_files(path)[0]
    print(describe(path))


@verb("after-failure", "after a failed Snakemake run: print each failed job's one-line error with its log, and remove "
      "the products built from its outputs so that the next run redoes them (the Snakefile's onerror handler)",
      lambda p: (p.add_argument("snakemake_log", nargs="+", help="Snakemake's log of the failed run "
                                "(.snakemake/log/<time>.snakemake.log)"),
                 p.add_argument("--root", default=".", help="the project folder Snakemake ran in")))
def _after_failure(args):
    from pipeline.failures import after_failure

    after_failure(args.snakemake_log, Path(args.root))


@verb("import-datarecord", "turn a 2016 DataRecord.txt log into one MCAP trial",
      lambda p: (_dataset_args(p), p.add_argument("--input", required=True), p.add_argument("--output", required=True)))
def _import_datarecord(args):
    from pipeline.io.kuka2016 import run_datarecord

    trial = run_datarecord(args.input, args.output, _dataset(args), __version__)
    skipped = trial.metadata["skipped_lines"]
    print(f"{args.input}: {len(trial.wrench)} rows kept" + (f"; skipped line(s) {skipped}" if skipped else ""))


@verb("import-jahmm", "turn a dataset's Jahmm sequence files into sequences.parquet",
      lambda p: (_dataset_args(p), _segment_args(p), p.add_argument("--output", required=True)))
def _import_jahmm(args):
    from pipeline.io.kuka2016 import run_jahmm

    sequences = run_jahmm(_dataset(args), _segment(args), args.output)
    print(f"{args.output}: {sequences['seq_id'].n_unique()} sequences")


def _ingest_args(p):
    _dataset_args(p)
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--inputs", nargs="+", help="MCAP trial files (all go into the one --output)")
    source.add_argument("--input-dir", nargs="+", help="folders: every *.mcap in each and every rosbag2 folder's storage "
                        "file, in name order; one --output per folder")
    p.add_argument("--output", nargs="+", required=True,
                   help="the frames.parquet to write: one for --inputs, one per folder of --input-dir")


@verb("ingest", "resample MCAP trials onto the 25 Hz grid → frames.parquet", _ingest_args)
def _ingest(args):
    from pipeline.core.errors import TrialFormatError
    from pipeline.io.ingest import run
    from pipeline.io.recorded import discover_trials

    cfg = _dataset(args)
    if args.inputs:
        if len(args.output) != 1:
            raise PipelineError("command line", "--output", f"expected one file for --inputs, got {len(args.output)}")
        units = [(args.inputs, args.output[0])]
    else:
        units = []
        for folder, output in _pairs(args, "input_dir", "output"):
            if not Path(folder).is_dir():
                raise TrialFormatError(folder, "--input-dir", "expected a folder of *.mcap trials, it does not exist")
            inputs = discover_trials(folder, cfg.exclude)
            if not inputs:
                raise TrialFormatError(folder, "", "expected *.mcap trials or rosbag2 folders in this folder, found none")
            units.append((inputs, output))

    def one(i: int) -> None:
        inputs, output = units[i]
        frames = run(inputs, output, cfg)
        print(f"{output}: {frames.height} ticks from {frames['trial_id'].n_unique()} trial(s)")

    _all_or_nothing([Path(output) for _, output in units], one)


@verb("segment", "cut labelled windows with a per-trial train/test split → sequences.parquet",
      lambda p: (_segment_args(p), p.add_argument("--inputs", nargs="+", required=True), p.add_argument("--output", required=True),
                 p.add_argument("--test-trials", nargs="+", help="the test split chosen by hand: these trial ids "
                                "test, the others train (default: the seeded split per stratum)")))
def _segment_verb(args):
    from pipeline.io.segment import run

    sequences = run(args.inputs, args.output, _segment(args), args.test_trials)
    print(f"{args.output}: {sequences['seq_id'].n_unique()} sequences")


def _simulate_args(p):
    p.add_argument("--campaign", required=True, help="campaign name (pipeline/sim/campaign.py CAMPAIGNS)")
    p.add_argument("--out-dir", required=True, help="raw/sim/<campaign>")
    p.add_argument("--sim-config", default="{}", help="the sim: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")
    p.add_argument("--dataset", default="sim", help="the simulated dataset's name (the trials' metadata)")


@verb("simulate", "simulate a campaign of the thesis protocol in MuJoCo → one MCAP file per trial", _simulate_args)
def _simulate(args):
    from pipeline.sim.campaign import CAMPAIGNS, run_campaign
    from pipeline.sim.config import sim_config_from_dict

    if args.campaign not in CAMPAIGNS:
        raise PipelineError("command line", "--campaign", f"expected one of {sorted(CAMPAIGNS)}, got {args.campaign!r}")
    cfg = sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config"))
    paths = run_campaign(args.campaign, Path(args.out_dir), cfg, args.seed, dataset=args.dataset)
    print(f"{args.out_dir}: {len(paths)} trial(s)")


def _crosssubject_args(p):
    p.add_argument("--crosssubject-config", default="{}", help="the crosssubject: config section as JSON")


def _crosssubject_config(args):
    from pipeline.sim.subjects import CrossSubjectConfig

    return CrossSubjectConfig.from_dict(load_json_arg(args.crosssubject_config, "--crosssubject-config"))


@verb("simulate-subjects", "simulate subjects of the cross-subject campaign (training trials in the three robot "
      "modes) → one MCAP file per trial, one folder per subject",
      lambda p: (p.add_argument("--subject", nargs="+", required=True, help="s01, s02, … (crosssubject.subjects of them)"),
                 p.add_argument("--out-dir", nargs="+", required=True, help="raw/crosssubject/<subject>, one per --subject"),
                 p.add_argument("--sim-config", default="{}", help="the sim: config section as JSON"),
                 p.add_argument("--seed", type=int, required=True, help="the config seed"), _crosssubject_args(p)))
def _simulate_subjects(args):
    from pipeline.sim.subjects import run_subject
    from pipeline.sim.config import sim_config_from_dict

    units = _pairs(args, "subject", "out_dir")
    cfg, cross = sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config")), _crosssubject_config(args)

    def one(i: int) -> None:
        subject, out_dir = units[i]
        paths = run_subject(subject, Path(out_dir), cfg, args.seed, cross)
        print(f"{out_dir}: {len(paths)} trial(s) of {subject}")

    _all_or_nothing([Path(out_dir) for _, out_dir in units], one)


def _cross_subject_args(p):
    p.add_argument("--sequences", nargs="+", required=True, help="processed/crosssubject/<subject>/sequences.parquet, one per subject")
    p.add_argument("--frames", nargs="+", required=True, help="the same subjects' frames.parquet, in the same order")
    p.add_argument("--selection", nargs="+", required=True, help="processed/<dataset>/models/<method>/selection.json of the HMM methods (numbers of states)")
    p.add_argument("--output", required=True, help="processed/crosssubject/cross_subject.parquet")
    p.add_argument("--table-stem", required=True, help="reports/tables/table_cross_subject")
    p.add_argument("--figure-stem", required=True, help="reports/figures/figure_cross_subject")
    p.add_argument("--hmm-config", required=True, help="the hmm: config section as JSON")
    p.add_argument("--recognizer-config", default="{}", help="the recognizers: config section as JSON")
    p.add_argument("--sim-config", default="{}", help="the sim: config section as JSON (the subjects' parameters in the notes)")
    p.add_argument("--seed", type=int, required=True, help="the config seed")


@verb("cross-subject", "leave-one-subject-out against within-subject training for every method, Welch's t-test of "
      "the gap → table_cross_subject, figure_cross_subject", _cross_subject_args)
def _cross_subject(args):
    from pipeline.studies.crosssubject import run
    from pipeline.recognize.factory import RecognizerConfig
    from pipeline.sim.config import sim_config_from_dict

    section = load_json_arg(args.recognizer_config, "--recognizer-config")
    from pipeline.core.catalog import SWITCHFUNC_CAMPAIGNS

    campaigns = section.get("switchfunc", {}).get("campaigns", list(SWITCHFUNC_CAMPAIGNS))
    results = run(args.sequences, args.frames, args.selection, output=args.output, table_stem=args.table_stem,
                  figure_stem=args.figure_stem, config=_hmm_config(args), switchfunc_campaigns=campaigns,
                  initial=RecognizerConfig.from_dict(section).initial,
                  sim=sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config")))
    print(f"{args.output}: {results.height} (protocol, subject, method) rows")


def _hmm_config(args):
    from pipeline.models.hmm import HmmTrainingConfig

    section = load_json_arg(args.hmm_config, "--hmm-config")
    keys = ("n_iter", "tol", "n_restarts", "covariance_floor", "kmeans_iter", "backend")
    return HmmTrainingConfig(seed=args.seed, **{k: section[k] for k in keys if k in section})


def _train_grid_args(p):
    p.add_argument("--sequences", required=True, help="sequences.parquet (for Table 4: the file of this length)")
    p.add_argument("--out-root", required=True, help="folder receiving states_<n>/cell.json and model files")
    p.add_argument("--method", required=True, choices=list(HMM_METHODS))
    p.add_argument("--column", required=True, help="grid column: window length (Tables 4, 8) or robot mode (Table 12)")
    p.add_argument("--states", type=int, nargs="+", required=True, help="numbers of states to train")
    p.add_argument("--hmm-config", required=True, help="the hmm: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")


@verb("train-grid", "train and score the HMM pairs of one selection-grid column (one cell per number of states)",
      _train_grid_args)
def _train_grid(args):
    from pipeline.models.grid import run_cells

    cells = run_cells(Path(args.sequences), Path(args.out_root), method=args.method, column=args.column,
                      states=args.states, config=_hmm_config(args))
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

    paths = run_table([Path(c) for c in args.cells], Path(args.out_stem), spec=THESIS_GRID_TABLES[args.table],
                      selection=Path(args.selection) if args.selection else None, notes=args.note)
    print(" ".join(str(p) for p in paths))


def _recognizer_args(p, models=True):
    p.add_argument("--recognizer-config", default="{}", help="the recognizers: config section as JSON")
    if models:
        p.add_argument("--models-root", required=True, help="folder holding <method>/ model folders")
    sf = p.add_mutually_exclusive_group(required=True)
    sf.add_argument("--switchfunc", help="SwitchFunc parameters (JSON from fit-switchfunc)")
    sf.add_argument("--switchfunc-thesis", action="store_true", help="the thesis' f0 = 6.47 N, δ = 5.33 N")


def _recognizer_setup(args):
    from pipeline.recognize.factory import THESIS_SWITCHFUNC, RecognizerConfig, read_switchfunc

    cfg = RecognizerConfig.from_dict(load_json_arg(args.recognizer_config, "--recognizer-config"))
    return cfg, (THESIS_SWITCHFUNC if args.switchfunc_thesis else read_switchfunc(args.switchfunc))


def _split_args(p, default: str) -> None:
    p.add_argument("--split-of", help="a sequences.parquet: keep only the trials of its --split (the segment stage splits per trial)")
    p.add_argument("--split", choices=("train", "test"), default=default, help=f"which split of --split-of (default {default})")


def _split_trials(args):
    from pipeline.io.sequences import split_trials

    return split_trials(args.split_of, args.split) if args.split_of else None


@verb("fit-switchfunc", "f0 = μ − σ/2 and δ = σ of F = sqrt(fx² + fy²) over the labelled ticks of the frames (thesis eqs. 24–26)",
      lambda p: (p.add_argument("--frames", nargs="+", required=True,
                                help="processed/sim/<campaign>/frames.parquet of the campaigns to fit on (recorded by folder name)"),
                 p.add_argument("--output", required=True), _split_args(p, "train")))
def _fit_switchfunc(args):
    from pipeline.recognize.factory import run_fit_switchfunc

    params = run_fit_switchfunc(args.frames, args.output, _split_trials(args))
    print(f"{args.output}: mu={params.mu:.3f} N, sigma={params.sigma:.3f} N, f0={params.f0:.3f} N, delta={params.delta:.3f} N")


def _closed_loop_args(p):
    p.add_argument("--campaign", nargs="+", required=True, help="evaluation campaigns (eval_rotation, eval_translation, eval_combined)")
    p.add_argument("--out-dir", nargs="+", required=True, help="one raw/sim/<campaign>/<method> per --campaign")
    p.add_argument("--sim-config", default="{}", help="the sim: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")
    _dataset_args(p)
    _recognizer_args(p)
    p.add_argument("--method", required=True, choices=METHOD_ORDER)


@verb("closed-loop", "simulate an evaluation campaign with a recognizer deciding the robot's mode", _closed_loop_args)
def _closed_loop(args):
    from pipeline.sim.closed_loop import run_closed_loop
    from pipeline.sim.config import sim_config_from_dict

    rec_cfg, switchfunc = _recognizer_setup(args)
    units = _pairs(args, "campaign", "out_dir")
    sim_cfg, dataset = sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config")), _dataset(args)

    def one(i: int) -> None:
        campaign, out_dir = units[i]
        paths = run_closed_loop(campaign, args.method, out_dir, sim_cfg, args.seed, dataset, args.models_root, rec_cfg, switchfunc)
        print(f"{out_dir}: {len(paths)} closed-loop trial(s) with {args.method}")

    _all_or_nothing([Path(out_dir) for _, out_dir in units], one)


def _replay_args(p):
    p.add_argument("--frames", nargs="+", required=True)
    p.add_argument("--methods", nargs="+", required=True, choices=METHOD_ORDER)
    p.add_argument("--output", nargs="+", required=True,
                   help="predictions.parquet: one for all --frames, or one per --frames file")
    _recognizer_args(p)
    _split_args(p, "test")


@verb("replay", "run recognizers offline over frames → per-tick predictions", _replay_args)
def _replay(args):
    from pipeline.recognize.factory import recognizers_for
    from pipeline.recognize.replay import run_replay

    rec_cfg, switchfunc = _recognizer_setup(args)
    recognizers = recognizers_for(args.methods, args.models_root, rec_cfg, switchfunc)
    units = [(args.frames, args.output[0])] if len(args.output) == 1 else [([f], o) for f, o in _pairs(args, "frames", "output")]
    trials = _split_trials(args)

    def one(i: int) -> None:
        frames, output = units[i]
        predictions = run_replay(frames, output, recognizers, trials)
        print(f"{output}: {predictions.height} decisions")

    _all_or_nothing([Path(output) for _, output in units], one)


def _evaluate_args(p):
    p.add_argument("--predictions", nargs="+", required=True)
    p.add_argument("--frames", nargs="+", required=True)
    p.add_argument("--metrics", required=True)
    p.add_argument("--latencies", required=True)
    p.add_argument("--tests", required=True)
    p.add_argument("--hold-s", type=float, default=0.2, help="how long a decision must hold to count as detected (s)")
    p.add_argument("--alpha", type=float, default=0.05)


@verb("evaluate", "per-trial metrics (with how each trial ended), intent changes with detection latencies, and tests "
      "between methods on the completed trials (Welch, paired t, Wilcoxon; Holm per metric)", _evaluate_args)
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

    paths = run_tables(args.out_dir, args.closed_metrics, args.closed_latencies, args.closed_tests,
                       args.fixed_metrics, args.fixed_tests, args.speed_frames, args.switchfunc, args.cv_variant)
    print(f"{args.out_dir}: {len(paths)} files")


def _findings_args(p):
    p.add_argument("--out-dir", required=True, help="folder receiving table_findings and table_findings_claims")
    for name, what in (("closed-metrics", "closed_loop_metrics.parquet"), ("closed-tests", "closed_loop_tests.parquet"),
                       ("fixed-metrics", "fixed_metrics.parquet"), ("fixed-tests", "fixed_tests.parquet")):
        p.add_argument(f"--{name}", required=True, help=f"the evaluation's {what} (pipeline evaluate)")
    p.add_argument("--switchfunc", help="SwitchFunc's params.json: its |F| fit and thresholds, said beside its findings")
    p.add_argument("--real-cells", nargs="*", default=[], help="cell.json files of Table 8 on the real kuka2016 windows")
    p.add_argument("--real-predictions", help="the real log's replay (processed/<dataset>/eval/predictions.parquet)")
    p.add_argument("--real-name", default="kuka2016", help="the real dataset's name, as the rows say it")


@verb("findings", "hold every claim the thesis' chapters 4–5 test against this run: a verdict per comparison and per claim",
      _findings_args)
def _findings(args):
    from pipeline.evaluation.findings import run_findings

    paths = run_findings(args.out_dir, args.closed_metrics, args.closed_tests, args.fixed_metrics, args.fixed_tests,
                         args.switchfunc, args.real_cells, args.real_predictions, args.real_name)
    print(" ".join(str(p) for p in paths))


def _seeds_args(p):
    p.add_argument("--seeds", nargs="+", type=int, required=True, help="the seeds to run the whole study at")
    p.add_argument("--out-dir", default="runs", help="each seed's run goes to <out-dir>/seed_<N>/; the spread table beside")
    p.add_argument("--cores", default="all", help="Snakemake's --cores for each seed's run")
    p.add_argument("--configfile", nargs="*", default=[], help="config files over workflow/config.yaml (as snakemake's)")
    p.add_argument("--project", default=".", help="the project root (its Snakefile and workflow/)")
    p.add_argument("snakemake_args", nargs="*", help="more Snakemake arguments for each run, after --")


@verb("seeds", "run the whole study at several seeds, each in its own folder, and tabulate the spread of the rows a change "
      "is judged on", _seeds_args)
def _seeds(args):
    from pipeline.studies.seeds import run

    runs, stem = run(Path(args.project), Path(args.out_dir), args.seeds, args.cores, [Path(f) for f in args.configfile],
                     args.snakemake_args)
    print(f"{stem}.md: {sum(r.returncode == 0 for r in runs)} of {len(runs)} seeds completed")
    failed = [r for r in runs if r.returncode != 0]
    if failed:
        raise PipelineError(failed[0].folder / "snakemake.log", "", f"the run at seed {failed[0].seed} failed "
                            f"(exit {failed[0].returncode}); seeds failed: {[r.seed for r in failed]}")


@verb("replay-table", "table of an open-loop replay: switches, agreement with recorded decisions",
      lambda p: (p.add_argument("--predictions", required=True), p.add_argument("--out-dir", required=True),
                 p.add_argument("--dataset", required=True)))
def _replay_table(args):
    from pipeline.report.eval_tables import run_replay_agreement_table

    print(" ".join(str(p) for p in run_replay_agreement_table(args.predictions, args.out_dir, args.dataset)))


def _recorded_tables_args(p):
    p.add_argument("--metrics", required=True, help="processed/<dataset>/eval/<source>/metrics.parquet (pipeline evaluate)")
    p.add_argument("--latencies", required=True, help="the same evaluation's latencies.parquet")
    p.add_argument("--tests", required=True, help="the same evaluation's tests.parquet")
    p.add_argument("--out-dir", required=True)
    p.add_argument("--dataset", required=True)
    p.add_argument("--source", required=True, choices=("own", "sim"), help="whose models: the dataset's own or the simulation's")


@verb("recorded-tables", "tables of a labelled recorded dataset replayed through the methods: accuracy, switches, "
      "tests between methods, detection latency", _recorded_tables_args)
def _recorded_tables(args):
    from pipeline.report.eval_tables import run_recorded_tables

    print(" ".join(str(p) for p in run_recorded_tables(args.metrics, args.latencies, args.tests, args.out_dir,
                                                        args.dataset, args.source)))


def _identify_args(p):
    p.add_argument("--frames", required=True, help="frames.parquet of the real log (kuka2016)")
    p.add_argument("--output", required=True, help="robot_identification.json")
    p.add_argument("--table-stem", required=True, help="reports/tables/table_robot_identification")
    p.add_argument("--sim-config", default="{}", help="the sim: config section as JSON (the simulator compared)")
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--real-sequences", help="sequences.parquet of windows that may have been cut from this log "
                   "(kuka2016): the log's ticks in its test split's windows are left out of every estimator")


@verb("identify", "identify servo lag and sensor noise from a real log; compare with the simulator", _identify_args)
def _identify(args):
    from pipeline.studies.identify import run
    from pipeline.sim.config import sim_config_from_dict

    sim_cfg = sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config"))
    document = run(args.frames, args.output, args.table_stem, True, args.seed, sim_cfg=sim_cfg,
                   real_sequences=args.real_sequences)
    failed = [c["quantity"] for c in document["comparison"] if c["within_25_percent"] is False]
    left = document["left_out"]
    left_text = (f"; left out {left['ticks_left_out']} ticks of {left['windows_found'].get('test', 0)} test-split windows"
                 if left else "")
    print(f"{args.output}: proposed {json.dumps(document['proposed_sim_config'], sort_keys=True)}; "
          f"outside 25 %: {failed or 'none'}{left_text}")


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
    _split_args(p, "test")


@verb("record", "write Rerun recordings (.rrd, with a default blueprint) of trials; several --out-dir make "
      "several sets, each other option given once (shared) or once per --out-dir", _record_args)
def _record(args):
    from pipeline.report.recording import run

    n = len(args.out_dir)
    columns = {}
    for name in ("mcap_dir", "frames", "predictions", "method"):
        values = getattr(args, name)
        if values is None or name == "mcap_dir" and args.mcaps:
            columns[name] = [None] * n
        elif len(values) in (1, n):
            columns[name] = values * n if len(values) == 1 else values
        else:
            raise PipelineError("command line", "--" + name.replace("_", "-"), f"expected 1 or {n} values (one per --out-dir), got {len(values)}")

    dataset = None
    if args.dataset_config:
        from pipeline.core.config import DatasetConfig

        dataset = DatasetConfig.from_dict(args.dataset, load_json_arg(args.dataset_config, "--dataset-config"))
    trials = _split_trials(args)

    def one(i: int) -> None:
        from pipeline.io.recorded import trial_id_of

        folder = columns["mcap_dir"][i]
        if folder is not None and not Path(folder).is_dir():
            raise PipelineError(folder, "--mcap-dir", "expected a folder of *.mcap trials, it does not exist")
        mcaps = args.mcaps or sorted(Path(folder).glob("*.mcap"))
        if trials is not None:  # the split's trials only (those the predictions cover)
            mcaps = [m for m in mcaps if trial_id_of(Path(m)) in trials]
        paths = run(mcaps, columns["frames"][i], columns["predictions"][i], args.out_dir[i], columns["method"][i], dataset)
        print(f"{args.out_dir[i]}: {len(paths)} recording(s)")

    _all_or_nothing([Path(d) for d in args.out_dir], one)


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
    paths = run_figures(Path(args.out_dir), frames=args.frames, predictions=args.predictions, metrics=args.metrics,
                        fast_slow_frames=args.fast_slow_frames, fast_slow_predictions=args.fast_slow_predictions,
                        latencies=args.latencies, welch=args.welch, welch_fast_slow=args.welch_fast_slow,
                        grids=grids, selections=selections, grid_real=args.grid_real,
                        selection_real=args.selection_real, real_name=args.real_name)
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
    import datetime

    from pipeline.core.config import config_hash, dataset_kind
    from pipeline.core.fileio import read_parquet
    from pipeline.report.report import run_report
    from pipeline.report.report_items import THESIS_ITEMS, eval_table_items, real_items, recorded_items
    from pipeline.sim.config import sim_config_from_dict

    config = load_json_arg(args.config_json, "--config-json")
    sim_cfg = sim_config_from_dict(config.get("sim", {}))
    # The date of the data, never the wall clock (the page must be reproducible).
    data_date = f"simulated trials: seed {config.get('seed')}, simulator config {sim_cfg.hash()}"
    if args.real_frames:
        frames, _ = read_parquet(args.real_frames)
        if "meta_start_unix_ms" in frames.columns:
            start = int(frames["meta_start_unix_ms"][0])
            day = datetime.datetime.fromtimestamp(start / 1000, tz=datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
            data_date += f"; real recording {args.reference or 'kuka2016'} started {day}"
    # Every dataset but the simulated one names its files with a _<dataset> suffix.
    suffixed = [name for name, section in (config.get("datasets") or {}).items() if dataset_kind(section) != "simulated"]
    out = run_report(Path(args.output), Path(args.tables_dir), Path(args.figures_dir), Path(args.rerun_dir),
                     expected=THESIS_ITEMS + eval_table_items() + real_items(args.reference) + recorded_items(config),
                     config_hash=config_hash(config), data_date=data_date, sim=sim_cfg, data_files=args.data_files,
                     datasets=suffixed)
    print(out)


def _validate_sim_args(p):
    p.add_argument("--sim-sequences", required=True, help="processed/sim/sequences.parquet")
    p.add_argument("--real-sequences", required=True, help="processed/kuka2016/sequences.parquet")
    p.add_argument("--output", required=True, help="the checks as JSON")
    p.add_argument("--table-dir", required=True,
                   help="receives table_sim_validation[_verdict, _statistics].{md,tex,csv}")
    p.add_argument("--figure-stem", required=True, help="<stem>.png and <stem>.svg")
    p.add_argument("--states", type=int, nargs="+", required=True, help="numbers of states of the cross-recognition")
    p.add_argument("--hmm-config", required=True, help="the hmm: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")
    p.add_argument("--subject-sequences", nargs="*", default=[],
                   help="processed/crosssubject/<id>/sequences.parquet of each simulated person (optional)")


@verb("validate-sim", "hold the simulated windows against the real ones: cross-recognition, a two-sample "
      "classifier, window statistics; the out-of-sample verdict → table_sim_validation[_verdict], figure_sim_validation",
      _validate_sim_args)
def _validate_sim(args):
    from pipeline.studies.validate import run

    document = run(args.sim_sequences, args.real_sequences, args.output, args.table_dir, args.figure_stem,
                   _hmm_config(args), args.states, args.seed, args.subject_sequences)
    print(f"{args.output}: {document['verdict']['sentence']}")


def _calibration_args(p):
    p.add_argument("--sim-config", required=True, help="the sim: config section as JSON")
    p.add_argument("--identification", help="processed/kuka2016/robot_identification.json (optional)")
    p.add_argument("--real-sequences", help="processed/kuka2016/sequences.parquet (optional; its train split only)")
    p.add_argument("--table-stem", required=True, help="<stem>.md, .tex, .csv")
    p.add_argument("--lift-fit", help="pipeline fit-lift's JSON (optional)")


@verb("calibration-table", "where each value of the simulated person and sensor comes from, beside what the "
      "recordings give → table_sim_calibration", _calibration_args)
def _calibration_table(args):
    from pipeline.sim.config import sim_config_from_dict
    from pipeline.studies.calibration import disagreeing, run

    table = run(sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config")), args.identification,
                args.real_sequences, args.table_stem, args.lift_fit)
    disagree = disagreeing(table)
    print(f"{args.table_stem}.md: {len(table.rows)} parameters; disagreeing with the recordings: {disagree or 'none'}")


def _fit_lift_args(p):
    p.add_argument("--sim-config", required=True, help="the sim: config section as JSON")
    p.add_argument("--real-sequences", required=True, help="processed/kuka2016/sequences.parquet (its train split only)")
    p.add_argument("--seed", type=int, required=True, help="the config seed")
    p.add_argument("--subjects", type=int, default=5, help="the fit's own simulated people, cal1..calN")
    p.add_argument("--trials-per-intent", type=int, default=5, help="training trials per robot mode and intent")
    p.add_argument("--output", required=True, help="the fit as JSON")


@verb("fit-lift", "fit person.moving_lift_n and translation_lift_n so the simulated windows' Ty level matches the "
      "real train split's → JSON", _fit_lift_args)
def _fit_lift(args):
    from pipeline.studies.calibration import lift_fit_subjects, run_lift_fit
    from pipeline.sim.config import sim_config_from_dict

    if args.subjects < 1 or args.trials_per_intent < 1:
        raise ConfigError("command line", "--subjects, --trials-per-intent", f"expected at least 1, got {args.subjects}, {args.trials_per_intent}")
    fit = run_lift_fit(sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config")), args.real_sequences,
                       args.seed, lift_fit_subjects(args.subjects), args.trials_per_intent, args.output)
    levels = ("not simulated: " + ", ".join(f"{name} would leave the valid range ({low:.3f}–{high:.3f} N)"
                                            for name, (low, high) in fit.proposed_ranges.items() if name in fit.outside)
              if fit.check is None else f"Ty level rotation {fit.check['rotation']:+.3f} / translation "
              f"{fit.check['translation']:+.3f} N·m")
    print(f"{args.output}: moving_lift {fit.moving_lift_n:.3f} N, translation_lift {fit.translation_lift_n:.3f} N; {levels} "
          f"(real {fit.target['rotation']:+.3f} / {fit.target['translation']:+.3f}; in use {fit.in_use['rotation']:+.3f} / "
          f"{fit.in_use['translation']:+.3f})")


def _select_variants_args(p):
    p.add_argument("--sequences", required=True, help="processed/kuka2016/sequences.parquet")
    p.add_argument("--output", required=True, help="the variants, folds and selection as JSON")
    p.add_argument("--table-stem", required=True, help="reports/tables/table_variants_<dataset>")
    p.add_argument("--figure-stem", required=True, help="<stem>.png and <stem>.svg")
    p.add_argument("--dataset", default="kuka2016", help="names the table (table_variants_<dataset>)")
    p.add_argument("--folds", type=int, default=3, help="grouped cross-validation folds on the train split")
    p.add_argument("--hmm-config", required=True, help="the hmm: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")


@verb("select-variants", "recognizer variants (features, covariance, states, window, decision) selected by grouped "
      "cross-validation on the train split, scored once on the test split → table_variants_<dataset>", _select_variants_args)
def _select_variants(args):
    from pipeline.studies.variants import run

    document = run(args.sequences, args.output, args.table_stem, args.figure_stem, _hmm_config(args),
                   n_folds=args.folds, dataset=args.dataset)
    chosen = document["selected"]
    print(f"{args.output}: {len(document['variants'])} variants; selected {chosen['variant']} (cv "
          f"{100 * chosen['cv_accuracy']:.1f} %, test {100 * chosen['test_accuracy']:.1f} %)")


def _train_variant_args(p):
    p.add_argument("--variants", required=True, help="processed/kuka2016/variants.json (from select-variants)")
    p.add_argument("--sequences", required=True, help="sequences.parquet whose train split the variant is fitted on")
    p.add_argument("--out-dir", required=True, help="models folder: rotation.json, translation.json, rule.json, selection.json")
    p.add_argument("--hmm-config", required=True, help="the hmm: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")


@verb("train-variant", "the variant select-variants chose (2HMMs_CV), fitted on a dataset's train split → its model "
      "files and decision rule", _train_variant_args)
def _train_variant(args):
    from pipeline.studies.train_variant import run_train_variant

    out = Path(args.out_dir)
    with outputs_or_nothing([out / name for name in METHODS[CV_METHOD].model_files]):
        summary = run_train_variant(args.variants, args.sequences, out, _hmm_config(args))
    accuracy = summary["test_accuracy"]
    print(f"{out}: {summary['method']} = {summary['variant']} on {args.sequences}; test split "
          + ("–" if accuracy is None else f"{100 * accuracy:.1f} %"))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pipeline", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"pipeline {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress (INFO)")
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for name, (help, arguments, fn) in VERBS.items():
        p = sub.add_parser(name, help=help, description=help)
        arguments(p)
        p.set_defaults(func=fn)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
