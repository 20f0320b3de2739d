# All DAG Python of the workflow: config validation, enabled datasets, inputs and params.
import json
import sys
from pathlib import Path

import pipeline
from pipeline.core.config import validate_config
from pipeline.core.errors import ConfigError

# One line naming the bad key, rather than the schema dump of snakemake.utils.validate.
try:
    validate_config(config, Path(workflow.basedir) / "workflow" / "schemas" / "config.schema.yaml")
except ConfigError as exc:
    sys.exit(f"error: {exc}")

# The simulator's section is checked by its own loader, which names a bad key.
from pipeline.sim.config import sim_config_from_dict

try:
    SIM_CONFIG = sim_config_from_dict(config["sim"])
except ConfigError as exc:
    sys.exit(f"error: {exc}")

# A change of the package's version reruns every rule that carries it (README, "Reruns").
PIPELINE_VERSION = pipeline.__version__
ENV = "../envs/pipeline.yaml"


# Datasets by kind (pipeline.core.config.DATASET_KINDS), never by name: the one simulated dataset, the
# kuka2016 ones whose folder is present (the first is the simulation's reference), the recorded MCAP ones.
from pipeline.core.config import datasets_of_kind, present_kuka2016, reference_dataset, simulated_dataset

SIM = simulated_dataset(config)
KUKA2016 = present_kuka2016(config)
REAL = reference_dataset(config)
for _name in datasets_of_kind(config, "kuka2016"):
    if _name not in KUKA2016:
        print(f"{_name}: skipped (folder {config['datasets'][_name]['path']} not found)", file=sys.stderr)


# A recorded dataset's trial_metadata and CSV files are checked before any job (not inside the ingest).
from pipeline.core.errors import PipelineError
from pipeline.io.recorded import check_at_start

for _name in datasets_of_kind(config, "mcap"):
    try:
        check_at_start(_name, config["datasets"][_name])
    except PipelineError as exc:
        sys.exit(f"error: {exc}")

# ...and its size against what its study needs: trials per robot mode and intent in each split.
from pipeline.core.config import SegmentConfig
from pipeline.io.datasize import census_at_start

for _name in datasets_of_kind(config, "mcap"):
    try:
        _lines, _problems = census_at_start(_name, config["datasets"][_name],
                                            SegmentConfig.from_dict(config["segment"], config["seed"]))
    except PipelineError as exc:
        sys.exit(f"error: {exc}")
    if _problems:
        sys.exit("\n".join([f"error: datasets.{_name}: too few trials for its study: " + "; ".join(_problems)] + _lines))
    if _lines:
        print("\n".join(_lines), file=sys.stderr)


# The cross-subject campaign's subject ids (s01 … sNN).
from pipeline.sim.subjects import subject_ids

CROSSSUBJECT_SUBJECTS = list(subject_ids(config["crosssubject"]["subjects"]))


def kuka2016_enabled():
    """Whether a reference kuka2016 dataset is present (validation, calibration, the fifth method)."""
    return REAL is not None


def one_of(names):
    """A wildcard constraint matching exactly these dataset names (none: matches nothing)."""
    return "|".join(names) or "(?!)"


def recorded_datasets():
    """Datasets of MCAP trials dropped under raw/<name>/ (kind mcap)."""
    return datasets_of_kind(config, "mcap")


def dataset_json(name):
    return json.dumps(config["datasets"][name], sort_keys=True)


def option(flag, *values):
    """A command-line option with its values (shell-quoted), or nothing when it has none."""
    import shlex

    return " ".join([flag, *(shlex.quote(str(v)) for v in values)]) if values else ""


def options(*pairs):
    """Several (flag, values) options: each one left out when it has no values."""
    return " ".join(filter(None, (option(flag, *([values] if isinstance(values, str) else values))
                                  for flag, values in pairs)))


def test_trials_args(name):
    """The segment verb's --test-trials for a dataset whose test split is chosen by hand."""
    return option("--test-trials", *config["datasets"][name].get("test_trials", []))


def segment_json():
    return json.dumps(config["segment"], sort_keys=True)


def kuka2016_file(wildcards):
    section = config["datasets"][wildcards.dataset]
    return str(Path(section["path"]) / section["datarecord"])


def kuka2016_sequence_files(wildcards):
    section = config["datasets"][wildcards.dataset]
    files = [str(Path(section["path"]) / f) for f in section["sequences"].values()]
    if section.get("test_sequences"):
        files += list(section["test_sequences"].values())
    return files


def recorded_trials(wildcards):
    """A recorded dataset's trial files: its *.mcap files and its rosbag2 folders' storage files."""
    from pipeline.io.recorded import discover_trials

    found = discover_trials(Path("raw", wildcards.dataset), config["datasets"][wildcards.dataset].get("exclude", []))
    if not found:
        raise ValueError(f"raw/{wildcards.dataset}: no *.mcap trials or rosbag2 folders for dataset {wildcards.dataset}")
    return [str(p) for p in found]


def recorded_tables(wildcards):
    """The annotation and trial-table CSV files a recorded dataset's config names (inputs of its ingest)."""
    section = config["datasets"][wildcards.dataset]
    return [section[k] for k in ("annotations", "trial_table") if section.get(k)]


def sim_json():
    return json.dumps(config["sim"], sort_keys=True)


def sim_training_frames(wildcards=None):
    return [f"processed/{SIM}/{c}/frames.parquet" for c in config["datasets"][SIM]["training_campaigns"]]


def switchfunc_frames(wildcards=None):
    """Frames whose labelled ticks SwitchFunc is fitted on (config recognizers.switchfunc.campaigns)."""
    from pipeline.core.config import switchfunc_campaigns

    return [f"processed/{SIM}/{c}/frames.parquet" for c in switchfunc_campaigns(config["recognizers"])]


# --- evaluation (Tables 5–24) ----------------------------------------------------------------

from pipeline.core.catalog import (CLOSED_LOOP_CAMPAIGNS, CV_METHOD, FIXED_CAMPAIGNS as FIXED_CAMPAIGN_NAMES,
                                   GRID_METHODS, GRID_OF_METHOD, GRIDS, METHODS as METHOD_SPECS, methods_to_run)

# Every registered method; the fifth is chosen on the reference kuka2016 windows and runs only with them.
METHODS = methods_to_run(kuka2016_enabled())
EVAL_CAMPAIGNS = list(CLOSED_LOOP_CAMPAIGNS)
FIXED_CAMPAIGNS = list(FIXED_CAMPAIGN_NAMES)
SWITCHFUNC_PARAMS = f"processed/{SIM}/models/SwitchFunc/params.json"
EVAL = f"processed/{SIM}/eval"  # the simulated study's predictions, metrics and tests


def recognizer_json():
    return json.dumps(config["recognizers"], sort_keys=True)


def model_inputs(dataset, method):
    """The files of a method's model folder its jobs depend on (pipeline.core.catalog.Method.model_files)."""
    spec = METHOD_SPECS[method]
    return [f"{models_dir(dataset, spec.folder)}/{name}" for name in spec.model_files]


def method_models(wildcards):
    return model_inputs(SIM, wildcards.method)


def all_model_inputs(wildcards=None):
    return [f for m in METHODS for f in model_inputs(SIM, m)]


def closed_loop_predictions(wildcards=None):
    return [f"{EVAL}/closed_loop/{c}/{m}.parquet" for c in EVAL_CAMPAIGNS for m in METHODS]


def closed_loop_frames(wildcards=None):
    return [f"processed/{SIM}/{c}/{m}/frames.parquet" for c in EVAL_CAMPAIGNS for m in METHODS]


def fixed_frames(wildcards=None):
    return [f"processed/{SIM}/{c}/frames.parquet" for c in FIXED_CAMPAIGNS]


def eval_table_files():
    # The evaluation's own list (pipeline.report.eval_tables.EVAL_TABLES): a table is added in that module alone.
    from pipeline.report.eval_tables import EVAL_TABLES

    return [f"reports/tables/{stem}{ext}" for stem in EVAL_TABLES for ext in (".md", ".tex", ".csv")]


def findings_files():
    from pipeline.evaluation.findings import FINDINGS_TABLES

    return [f"reports/tables/{stem}{ext}" for stem in FINDINGS_TABLES for ext in (".md", ".tex", ".csv")]


# --- report ---------------------------------------------------------------------------------

from pipeline.core.catalog import STUDY_FIGURES, selection_figure_stem


def figure_files():
    stems = list(STUDY_FIGURES) + ([selection_figure_stem(GRIDS[8].slug, REAL)] if REAL else [])
    return [f"reports/figures/{stem}{ext}" for stem in stems for ext in (".png", ".svg")]


def kuka2016_targets(name):
    """What a kuka2016 dataset goes through: its frames and sequences, Table 8 on its windows, the replay
    of its log with its own models against the online decisions, and its recording."""
    return ([f"processed/{name}/frames.parquet", f"processed/{name}/sequences.parquet"] + grid_targets(name, [8])
            + [f"reports/tables/table_replay_agreement_{name}{ext}" for ext in (".md", ".tex", ".csv")]
            + [f"reports/rerun/{name}"])


def reference_products():
    """What the reference kuka2016 dataset adds to the report (nothing when none is present)."""
    if REAL is None:
        return []
    return (kuka2016_targets(REAL)
            + [f"reports/tables/table_robot_identification{ext}" for ext in (".md", ".tex", ".csv")]
            + [f"reports/tables/{s}.md" for s in ("table_sim_validation", "table_sim_validation_verdict",
                                                  "table_sim_validation_statistics", "table_sim_calibration")]
            + ["reports/figures/figure_sim_validation.png"]
            + [f"reports/tables/table_variants_{REAL}.md", f"reports/figures/figure_variants_window_{REAL}.png"]
            + [f"reports/tables/table_families_{REAL}.md", f"reports/figures/figure_families_window_{REAL}.png"])


def rerun_dirs():
    """One folder of recordings per (campaign, method): closed-loop trials and the fixed-mode replays."""
    return [f"reports/rerun/{c}/{m}" for c in EVAL_CAMPAIGNS + FIXED_CAMPAIGNS for m in METHODS]


def config_json():
    return json.dumps(config, sort_keys=True, default=str)


def all_targets():
    targets = [f"processed/{SIM}/sequences.parquet"]
    targets += grid_targets(SIM, [4, 8, 12])
    targets += eval_table_files()
    targets += rerun_dirs()
    targets += figure_files() + ["reports/report.html"]
    for name in KUKA2016:
        targets += kuka2016_targets(name)
    if REAL:
        targets += [f"processed/{REAL}/robot_identification.json"]
    for name in recorded_datasets():
        targets += [f"processed/{name}/frames.parquet", f"processed/{name}/sequences.parquet"]
    for name in studied_datasets():
        targets += study_targets(name)
    return targets


# --- the study of a labelled recorded dataset (config datasets.<name>.study) ------------------

STUDY_SOURCES = {"own": "own_methods", "sim": "sim_methods"}  # whose models a replay runs with
STUDY_TABLES = ("replay_accuracy", "replay_switches", "replay_tests", "replay_latency")


def study(name):
    return config["datasets"][name].get("study") or {}


def studied_datasets():
    return [name for name in recorded_datasets() if study(name)]


def study_methods(name, source):
    methods = list(study(name).get(STUDY_SOURCES[source], []))
    if CV_METHOD in methods and CV_METHOD not in METHODS:
        sys.exit(f"error: config: datasets.{name}.study.{STUDY_SOURCES[source]}: {CV_METHOD} runs only when the "
                 "kuka2016 data are present")
    return methods


def study_sources(name):
    return [source for source in STUDY_SOURCES if study_methods(name, source)]


def study_switchfunc(name, source):
    return f"processed/{name}/models/SwitchFunc/params.json" if source == "own" else SWITCHFUNC_PARAMS


def study_model_inputs(wildcards):
    """What a replay of the dataset loads: the selected models of its methods and SwitchFunc's parameters."""
    name, source = wildcards.dataset, wildcards.source
    methods = study_methods(name, source)
    files = [f for m in methods for f in model_inputs(name if source == "own" else SIM, m)]
    return files + ([study_switchfunc(name, source)] if "SwitchFunc" in methods else [])


def study_targets(name):
    targets = grid_targets(name, study(name).get("grids", []))
    for source in study_sources(name):
        targets += [f"reports/tables/table_{t}_{source}_{name}{ext}" for t in STUDY_TABLES for ext in (".md", ".tex", ".csv")]
        targets.append(f"reports/rerun/{name}/{source}")
    return targets


# --- model selection grids (Tables 4, 8, 12) -------------------------------------------------

GRID_TABLES = GRID_METHODS  # table number → the method selected from that grid
TABLE_SLUGS = {number: grid.slug for number, grid in GRIDS.items()}


def hmm_json():
    return json.dumps({k: v for k, v in config["hmm"].items() if k != "grids"}, sort_keys=True)


def grid_columns(dataset, method):
    """Grid columns of a method: window lengths (Table 4), the configured window (Table 8) or robot modes (Table 12)."""
    grid = GRID_OF_METHOD[method]
    if grid.columns == "lengths":
        return [str(n) for n in config["hmm"]["grids"][grid.config_key]["lengths"]]
    if grid.columns == "window":
        return [str(config["segment"]["window"])]
    return ["rotation", "translation"]


def grid_states(method):
    return config["hmm"]["grids"][GRID_OF_METHOD[method].config_key]["states"]


def grid_cells(dataset, method):
    return [
        f"processed/{dataset}/grid/{method}/{column}/states_{n}/cell.json"
        for column in grid_columns(dataset, method)
        for n in grid_states(method)
    ]


def column_cells(method):
    """The cell files one training job writes: every number of states of one grid column."""
    return expand(
        "processed/{{dataset}}/grid/{method}/{{column}}/states_{n}/cell.json", method=method, n=grid_states(method)
    )


def grid_sequences(dataset, method, column):
    """The sequences a grid column trains on: Table 4 columns are window lengths."""
    if GRID_OF_METHOD[method].columns == "lengths" and column != str(config["segment"]["window"]):
        return f"processed/{dataset}/sequences_L{column}.parquet"
    return f"processed/{dataset}/sequences.parquet"


def models_root(dataset):
    """Every dataset's models, in the same layout: processed/<dataset>/models/<method>/."""
    return f"processed/{dataset}/models"


def models_dir(dataset, method):
    return f"{models_root(dataset)}/{method}"


def selection_file(dataset, method):
    return f"{models_dir(dataset, method)}/selection.json"


def grid_targets(dataset, tables):
    # The simulated dataset's tables are the thesis' own (no suffix); every other dataset's say whose.
    suffix = "" if dataset == SIM else f"_{dataset}"
    targets = []
    for number in tables:
        stem = f"reports/tables/table_{number:02d}_{TABLE_SLUGS[number]}{suffix}"
        targets += [f"{stem}.md", f"{stem}.tex", f"{stem}.csv"]
        targets.append(selection_file(dataset, GRID_TABLES[number]))
    return targets
