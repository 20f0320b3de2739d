# MCAP trials → 25 Hz frames (DESIGN.md stage 3).


rule ingest_datarecord:
    input:
        "raw/{dataset}/datarecord.mcap",
    output:
        "processed/{dataset}/frames.parquet",
    log:
        "logs/ingest/{dataset}.log",
    wildcard_constraints:
        dataset=one_of(KUKA2016),
    params:
        dataset=lambda w: dataset_json(w.dataset),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline ingest --dataset {wildcards.dataset} --dataset-config {params.dataset:q}"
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
        dataset=one_of(recorded_datasets()),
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
        f"raw/{SIM}/{{campaign}}",
    output:
        f"processed/{SIM}/{{campaign}}/frames.parquet",
    log:
        f"logs/ingest/{SIM}_{{campaign}}.log",
    wildcard_constraints:
        campaign="[a-z_]+",
    params:
        dataset=lambda w: dataset_json(SIM),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        f"pipeline ingest --dataset {SIM} --dataset-config {{params.dataset:q}}"
        " --input-dir {input:q} --output {output:q} > {log:q} 2>&1"
