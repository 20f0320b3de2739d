"""The verbs that bring data in: a trial's summary, the 2016 files imported, MCAP trials ingested onto
the 25 Hz grid and cut into labelled windows, and the simulated campaigns (the thesis protocol, the
cross-subject people, the closed loop with a recognizer deciding the robot's mode); :mod:`pipeline.io`
and :mod:`pipeline.sim` do the work."""

from __future__ import annotations

from pathlib import Path

from pipeline import __version__
from pipeline.cli import (
    add_dataset_args,
    add_recognizer_args,
    add_segment_args,
    all_or_nothing,
    dataset_config,
    pairs,
    recognizer_setup,
    segment_config,
    verb,
)
from pipeline.core.catalog import METHOD_ORDER
from pipeline.core.config import load_json_arg
from pipeline.core.errors import PipelineError


@verb(
    "inspect",
    "print a JSON summary of an MCAP trial (topics, types, counts, metadata)",
    lambda p: p.add_argument("mcap", help="an MCAP trial file, or a rosbag2 folder (its storage file)"),
)
def _inspect(args):
    from pipeline.io.mcap_trial import describe
    from pipeline.io.recorded import trial_file

    print(describe(trial_file(args.mcap)))


@verb(
    "import-datarecord",
    "turn a 2016 DataRecord.txt log into one MCAP trial",
    lambda p: (add_dataset_args(p), p.add_argument("--input", required=True), p.add_argument("--output", required=True)),
)
def _import_datarecord(args):
    from pipeline.io.kuka2016 import run_datarecord

    trial = run_datarecord(args.input, args.output, dataset_config(args), __version__)
    skipped = trial.metadata["skipped_lines"]
    print(f"{args.input}: {len(trial.wrench)} rows kept" + (f"; skipped line(s) {skipped}" if skipped else ""))


@verb(
    "import-jahmm",
    "turn a dataset's Jahmm sequence files into sequences.parquet",
    lambda p: (add_dataset_args(p), add_segment_args(p), p.add_argument("--output", required=True)),
)
def _import_jahmm(args):
    from pipeline.io.kuka2016 import run_jahmm

    sequences = run_jahmm(dataset_config(args), segment_config(args), args.output)
    print(f"{args.output}: {sequences['seq_id'].n_unique()} sequences")


def _ingest_args(p):
    add_dataset_args(p)
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--inputs", nargs="+", help="MCAP trial files (all go into the one --output)")
    source.add_argument(
        "--input-dir",
        nargs="+",
        help="folders: every *.mcap in each and every rosbag2 folder's storage file, in name order; one --output per folder",
    )
    p.add_argument(
        "--output", nargs="+", required=True, help="the frames.parquet to write: one for --inputs, one per folder of --input-dir"
    )


@verb("ingest", "resample MCAP trials onto the 25 Hz grid → frames.parquet", _ingest_args)
def _ingest(args):
    from pipeline.io.ingest import run
    from pipeline.io.recorded import folder_trials

    cfg = dataset_config(args)
    if args.inputs:
        if len(args.output) != 1:
            raise PipelineError("command line", "--output", f"expected one file for --inputs, got {len(args.output)}")
        units = [(args.inputs, args.output[0])]
    else:
        units = [(folder_trials(folder, cfg.exclude), output) for folder, output in pairs(args, "input_dir", "output")]

    def one(i: int) -> None:
        inputs, output = units[i]
        frames = run(inputs, output, cfg)
        print(f"{output}: {frames.height} ticks from {frames['trial_id'].n_unique()} trial(s)")

    all_or_nothing([Path(output) for _, output in units], one)


@verb(
    "segment",
    "cut labelled windows with a per-trial train/test split → sequences.parquet",
    lambda p: (
        add_segment_args(p),
        p.add_argument("--inputs", nargs="+", required=True),
        p.add_argument("--output", required=True),
        p.add_argument(
            "--test-trials",
            nargs="+",
            help="the test split chosen by hand: these trial ids test, the others train (default: the seeded split per stratum)",
        ),
    ),
)
def _segment_verb(args):
    from pipeline.io.segment import run

    sequences = run(args.inputs, args.output, segment_config(args), args.test_trials)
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


@verb(
    "simulate-subjects",
    "simulate subjects of the cross-subject campaign (training trials in the three robot "
    "modes) → one MCAP file per trial, one folder per subject",
    lambda p: (
        p.add_argument("--subject", nargs="+", required=True, help="s01, s02, … (crosssubject.subjects of them)"),
        p.add_argument("--out-dir", nargs="+", required=True, help="raw/crosssubject/<subject>, one per --subject"),
        p.add_argument("--sim-config", default="{}", help="the sim: config section as JSON"),
        p.add_argument("--seed", type=int, required=True, help="the config seed"),
        _crosssubject_args(p),
    ),
)
def _simulate_subjects(args):
    from pipeline.sim.subjects import run_subject
    from pipeline.sim.config import sim_config_from_dict

    units = pairs(args, "subject", "out_dir")
    cfg, cross = sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config")), _crosssubject_config(args)

    def one(i: int) -> None:
        subject, out_dir = units[i]
        paths = run_subject(subject, Path(out_dir), cfg, args.seed, cross)
        print(f"{out_dir}: {len(paths)} trial(s) of {subject}")

    all_or_nothing([Path(out_dir) for _, out_dir in units], one)


def _closed_loop_args(p):
    p.add_argument("--campaign", nargs="+", required=True, help="evaluation campaigns (eval_rotation, eval_translation, eval_combined)")
    p.add_argument("--out-dir", nargs="+", required=True, help="one raw/sim/<campaign>/<method> per --campaign")
    p.add_argument("--sim-config", default="{}", help="the sim: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")
    add_dataset_args(p)
    add_recognizer_args(p)
    p.add_argument("--method", required=True, choices=METHOD_ORDER)


@verb("closed-loop", "simulate an evaluation campaign with a recognizer deciding the robot's mode", _closed_loop_args)
def _closed_loop(args):
    from pipeline.sim.closed_loop import run_closed_loop
    from pipeline.sim.config import sim_config_from_dict

    rec_cfg, switchfunc = recognizer_setup(args)
    units = pairs(args, "campaign", "out_dir")
    sim_cfg, dataset = sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config")), dataset_config(args)

    def one(i: int) -> None:
        campaign, out_dir = units[i]
        paths = run_closed_loop(campaign, args.method, out_dir, sim_cfg, args.seed, dataset, args.models_root, rec_cfg, switchfunc)
        print(f"{out_dir}: {len(paths)} closed-loop trial(s) with {args.method}")

    all_or_nothing([Path(out_dir) for _, out_dir in units], one)
