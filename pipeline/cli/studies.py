"""The verbs of the studies beyond the thesis' tables: the robot identified from the real log, the
simulation held against the real windows and the source of each simulated value, the lift fit, the
recognizer variants, the cross-subject evaluation and the study at several seeds; and the Snakefile's
onerror handler. :mod:`pipeline.studies` and :mod:`pipeline.failures` do the work."""

from __future__ import annotations

from pathlib import Path

from pipeline.cli import hmm_config, verb
from pipeline.core.config import load_json_arg, switchfunc_campaigns
from pipeline.core.errors import ConfigError


@verb(
    "after-failure",
    "after a failed Snakemake run: print each failed job's one-line error with its log, and remove "
    "the products built from its outputs so that the next run redoes them (the Snakefile's onerror handler)",
    lambda p: (
        p.add_argument("snakemake_log", nargs="+", help="Snakemake's log of the failed run (.snakemake/log/<time>.snakemake.log)"),
        p.add_argument("--root", default=".", help="the project folder Snakemake ran in"),
    ),
)
def _after_failure(args):
    from pipeline.failures import after_failure

    after_failure(args.snakemake_log, Path(args.root))


def _cross_subject_args(p):
    p.add_argument("--sequences", nargs="+", required=True, help="processed/crosssubject/<subject>/sequences.parquet, one per subject")
    p.add_argument("--frames", nargs="+", required=True, help="the same subjects' frames.parquet, in the same order")
    p.add_argument(
        "--selection",
        nargs="+",
        required=True,
        help="processed/<dataset>/models/<method>/selection.json of the HMM methods (numbers of states)",
    )
    p.add_argument("--output", required=True, help="processed/crosssubject/cross_subject.parquet")
    p.add_argument("--table-stem", required=True, help="reports/tables/table_cross_subject")
    p.add_argument("--figure-stem", required=True, help="reports/figures/figure_cross_subject")
    p.add_argument("--hmm-config", required=True, help="the hmm: config section as JSON")
    p.add_argument("--recognizer-config", default="{}", help="the recognizers: config section as JSON")
    p.add_argument("--sim-config", default="{}", help="the sim: config section as JSON (the subjects' parameters in the notes)")
    p.add_argument("--seed", type=int, required=True, help="the config seed")


@verb(
    "cross-subject",
    "leave-one-subject-out against within-subject training for every method, Welch's t-test of "
    "the gap → table_cross_subject, figure_cross_subject",
    _cross_subject_args,
)
def _cross_subject(args):
    from pipeline.recognize.factory import RecognizerConfig
    from pipeline.sim.config import sim_config_from_dict
    from pipeline.studies.crosssubject import run

    section = load_json_arg(args.recognizer_config, "--recognizer-config")
    campaigns = switchfunc_campaigns(section)
    results = run(
        args.sequences,
        args.frames,
        args.selection,
        output=args.output,
        table_stem=args.table_stem,
        figure_stem=args.figure_stem,
        config=hmm_config(args),
        switchfunc_campaigns=campaigns,
        initial=RecognizerConfig.from_dict(section).initial,
        sim=sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config")),
    )
    print(f"{args.output}: {results.height} (protocol, subject, method) rows")


def _seeds_args(p):
    p.add_argument("--seeds", nargs="+", type=int, required=True, help="the seeds to run the whole study at")
    p.add_argument("--out-dir", default="runs", help="each seed's run goes to <out-dir>/seed_<N>/; the spread table beside")
    p.add_argument("--cores", default="all", help="Snakemake's --cores for each seed's run")
    p.add_argument("--configfile", nargs="*", default=[], help="config files over workflow/config.yaml (as snakemake's)")
    p.add_argument("--project", default=".", help="the project root (its Snakefile and workflow/)")
    p.add_argument("snakemake_args", nargs="*", help="more Snakemake arguments for each run, after --")


@verb(
    "seeds",
    "run the whole study at several seeds, each in its own folder, and tabulate the spread of the rows a change is judged on",
    _seeds_args,
)
def _seeds(args):
    from pipeline.studies.seeds import check_completed, run

    runs, stem = run(
        Path(args.project), Path(args.out_dir), args.seeds, args.cores, [Path(f) for f in args.configfile], args.snakemake_args
    )
    print(f"{stem}.md: {sum(r.returncode == 0 for r in runs)} of {len(runs)} seeds completed")
    check_completed(runs)


def _identify_args(p):
    p.add_argument("--frames", required=True, help="frames.parquet of the real log (kuka2016)")
    p.add_argument("--output", required=True, help="robot_identification.json")
    p.add_argument("--table-stem", required=True, help="reports/tables/table_robot_identification")
    p.add_argument("--sim-config", default="{}", help="the sim: config section as JSON (the simulator compared)")
    p.add_argument("--seed", type=int, required=True)
    p.add_argument(
        "--real-sequences",
        help="sequences.parquet of windows that may have been cut from this log "
        "(kuka2016): the log's ticks in its test split's windows are left out of every estimator",
    )


@verb("identify", "identify servo lag and sensor noise from a real log; compare with the simulator", _identify_args)
def _identify(args):
    from pipeline.sim.config import sim_config_from_dict
    from pipeline.studies.identify import identification_summary, run

    sim_cfg = sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config"))
    document = run(args.frames, args.output, args.table_stem, True, args.seed, sim_cfg=sim_cfg, real_sequences=args.real_sequences)
    print(f"{args.output}: {identification_summary(document)}")


def _validate_sim_args(p):
    p.add_argument("--sim-sequences", required=True, help="processed/sim/sequences.parquet")
    p.add_argument("--real-sequences", required=True, help="processed/kuka2016/sequences.parquet")
    p.add_argument("--output", required=True, help="the checks as JSON")
    p.add_argument("--table-dir", required=True, help="receives table_sim_validation[_verdict, _statistics].{md,tex,csv}")
    p.add_argument("--figure-stem", required=True, help="<stem>.png and <stem>.svg")
    p.add_argument("--states", type=int, nargs="+", required=True, help="numbers of states of the cross-recognition")
    p.add_argument("--hmm-config", required=True, help="the hmm: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")
    p.add_argument(
        "--subject-sequences",
        nargs="*",
        default=[],
        help="processed/crosssubject/<id>/sequences.parquet of each simulated person (optional)",
    )


@verb(
    "validate-sim",
    "hold the simulated windows against the real ones: cross-recognition, a two-sample "
    "classifier, window statistics; the out-of-sample verdict → table_sim_validation[_verdict], figure_sim_validation",
    _validate_sim_args,
)
def _validate_sim(args):
    from pipeline.studies.validate import run

    document = run(
        args.sim_sequences,
        args.real_sequences,
        args.output,
        args.table_dir,
        args.figure_stem,
        hmm_config(args),
        args.states,
        args.seed,
        args.subject_sequences,
    )
    print(f"{args.output}: {document['verdict']['sentence']}")


def _calibration_args(p):
    p.add_argument("--sim-config", required=True, help="the sim: config section as JSON")
    p.add_argument("--identification", help="processed/kuka2016/robot_identification.json (optional)")
    p.add_argument("--real-sequences", help="processed/kuka2016/sequences.parquet (optional; its train split only)")
    p.add_argument("--table-stem", required=True, help="<stem>.md, .tex, .csv")
    p.add_argument("--lift-fit", help="pipeline fit-lift's JSON (optional)")


@verb(
    "calibration-table",
    "where each value of the simulated person and sensor comes from, beside what the recordings give → table_sim_calibration",
    _calibration_args,
)
def _calibration_table(args):
    from pipeline.sim.config import sim_config_from_dict
    from pipeline.studies.calibration import disagreeing, run

    table = run(
        sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config")),
        args.identification,
        args.real_sequences,
        args.table_stem,
        args.lift_fit,
    )
    disagree = disagreeing(table)
    print(f"{args.table_stem}.md: {len(table.rows)} parameters; disagreeing with the recordings: {disagree or 'none'}")


def _fit_lift_args(p):
    p.add_argument("--sim-config", required=True, help="the sim: config section as JSON")
    p.add_argument("--real-sequences", required=True, help="processed/kuka2016/sequences.parquet (its train split only)")
    p.add_argument("--seed", type=int, required=True, help="the config seed")
    p.add_argument("--subjects", type=int, default=5, help="the fit's own simulated people, cal1..calN")
    p.add_argument("--trials-per-intent", type=int, default=5, help="training trials per robot mode and intent")
    p.add_argument("--output", required=True, help="the fit as JSON")


@verb(
    "fit-lift",
    "fit person.moving_lift_n and translation_lift_n so the simulated windows' Ty level matches the real train split's → JSON",
    _fit_lift_args,
)
def _fit_lift(args):
    from pipeline.sim.config import sim_config_from_dict
    from pipeline.studies.lift_fit import lift_fit_subjects, lift_fit_summary, run_lift_fit

    if args.subjects < 1 or args.trials_per_intent < 1:
        raise ConfigError(
            "command line", "--subjects, --trials-per-intent", f"expected at least 1, got {args.subjects}, {args.trials_per_intent}"
        )
    fit = run_lift_fit(
        sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config")),
        args.real_sequences,
        args.seed,
        lift_fit_subjects(args.subjects),
        args.trials_per_intent,
        args.output,
    )
    print(f"{args.output}: {lift_fit_summary(fit)}")


def _cv_study_args(p, output: str, table: str):
    """The options of a study selected by grouped cross-validation on a dataset's windows (variants, families)."""
    p.add_argument("--sequences", required=True, help="processed/kuka2016/sequences.parquet")
    p.add_argument("--output", required=True, help=output)
    p.add_argument("--table-stem", required=True, help=f"reports/tables/{table}_<dataset>")
    p.add_argument("--figure-stem", required=True, help="<stem>.png and <stem>.svg")
    p.add_argument("--dataset", default="kuka2016", help=f"names the table ({table}_<dataset>)")
    p.add_argument("--folds", type=int, default=3, help="grouped cross-validation folds on the train split")
    p.add_argument("--hmm-config", required=True, help="the hmm: config section as JSON")
    p.add_argument("--seed", type=int, required=True, help="the config seed")


def _select_variants_args(p):
    _cv_study_args(p, "the variants, folds and selection as JSON", "table_variants")


@verb(
    "select-variants",
    "recognizer variants (features, covariance, states, window, decision) selected by grouped "
    "cross-validation on the train split, scored once on the test split → table_variants_<dataset>",
    _select_variants_args,
)
def _select_variants(args):
    from pipeline.studies.variants import run

    document = run(
        args.sequences, args.output, args.table_stem, args.figure_stem, hmm_config(args), n_folds=args.folds, dataset=args.dataset
    )
    chosen = document["selected"]
    print(
        f"{args.output}: {len(document['variants'])} variants; selected {chosen['variant']} (cv "
        f"{100 * chosen['cv_accuracy']:.1f} %, test {100 * chosen['test_accuracy']:.1f} %)"
    )


def _select_families_args(p):
    _cv_study_args(p, "every family and window with its cv and test accuracy, as JSON", "table_families")


@verb(
    "select-families",
    "classifier families beyond the HMM pair (window statistics with logistic regression or boosted trees, HMM "
    "posteriors) at L = 5…25 ticks, chosen by grouped cross-validation on the train split, scored once on "
    "the test split → table_families_<dataset>",
    _select_families_args,
)
def _select_families(args):
    from pipeline.studies.families import run

    document = run(
        args.sequences, args.output, args.table_stem, args.figure_stem, hmm_config(args), n_folds=args.folds, dataset=args.dataset
    )
    chosen = document["chosen"]
    print(
        f"{args.output}: {len(document['rows'])} family × window rows; chosen {chosen['family']} at L = {chosen['window']} "
        f"(cv {100 * chosen['cv_accuracy']:.1f} %, test {100 * chosen['test_accuracy']:.1f} %)"
    )
