# All DAG Python of the workflow: config validation, enabled datasets, inputs and params.
import json
import sys
from pathlib import Path

import pipeline
from pipeline.config import validate_config
from pipeline.errors import ConfigError

# One line naming the bad key, rather than the schema dump of snakemake.utils.validate.
try:
    validate_config(config, Path(workflow.basedir) / "workflow" / "schemas" / "config.schema.yaml")
except ConfigError as exc:
    sys.exit(f"error: {exc}")

# A change of the package's version reruns every rule that carries it (README, "Reruns").
PIPELINE_VERSION = pipeline.__version__
ENV = "../envs/pipeline.yaml"


def kuka2016_enabled():
    section = config["datasets"].get("kuka2016")
    return section is not None and Path(section["path"]).is_dir()


if "kuka2016" in config["datasets"] and not kuka2016_enabled():
    print(
        f"kuka2016: skipped (folder {config['datasets']['kuka2016']['path']} not found)",
        file=sys.stderr,
    )


def recorded_datasets():
    """Datasets of MCAP trials dropped under raw/<name>/ (every dataset but kuka2016 and sim)."""
    return [name for name in config["datasets"] if name not in ("kuka2016", "sim")]


def dataset_json(name):
    return json.dumps(config["datasets"][name], sort_keys=True)


def segment_json():
    return json.dumps(config["segment"], sort_keys=True)


def kuka2016_file(key):
    section = config["datasets"]["kuka2016"]
    return str(Path(section["path"]) / section[key])


def kuka2016_sequence_files(wildcards=None):
    section = config["datasets"]["kuka2016"]
    files = [str(Path(section["path"]) / f) for f in section["sequences"].values()]
    if section.get("test_sequences"):
        files += list(section["test_sequences"].values())
    return files


def recorded_trials(wildcards):
    found = sorted(Path("raw", wildcards.dataset).glob("*.mcap"))
    if not found:
        raise ValueError(f"raw/{wildcards.dataset}: no *.mcap trials for dataset {wildcards.dataset}")
    return [str(p) for p in found]


def all_targets():
    targets = []
    if kuka2016_enabled():
        targets += ["processed/kuka2016/frames.parquet", "processed/kuka2016/sequences.parquet"]
    for name in recorded_datasets():
        targets += [f"processed/{name}/frames.parquet", f"processed/{name}/sequences.parquet"]
    return targets
