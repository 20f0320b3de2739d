# MCAP trials → 25 Hz frames (DESIGN.md stage 3).


rule ingest_kuka2016:
    input:
        "raw/kuka2016/datarecord.mcap",
    output:
        "processed/kuka2016/frames.parquet",
    log:
        "logs/ingest/kuka2016.log",
    params:
        dataset=lambda w: dataset_json("kuka2016"),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline ingest --dataset kuka2016 --dataset-config {params.dataset:q}"
        " --inputs {input:q} --output {output:q} > {log:q} 2>&1"


rule ingest_recorded:
    input:
        trials=recorded_trials,
        tables=recorded_tables,
    output:
        "processed/{dataset}/frames.parquet",
    log:
        "logs/ingest/{dataset}.log",
    wildcard_constraints:
        dataset="|".join(recorded_datasets()) or "(?!)",
    params:
        dataset=lambda w: dataset_json(w.dataset),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline ingest --dataset {wildcards.dataset} --dataset-config {params.dataset:q}"
        " --inputs {input.trials:q} --output {output:q} > {log:q} 2>&1"


rule ingest_campaign:
    input:
        "raw/sim/{campaign}",
    output:
        "processed/sim/{campaign}/frames.parquet",
    log:
        "logs/ingest/sim_{campaign}.log",
    wildcard_constraints:
        campaign="[a-z_]+",
    params:
        dataset=lambda w: dataset_json("sim"),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline ingest --dataset sim --dataset-config {params.dataset:q}"
        " --input-dir {input:q} --output {output:q} > {log:q} 2>&1"
