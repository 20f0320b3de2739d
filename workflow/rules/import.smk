# Recorded data in other formats → MCAP trials or sequences (DESIGN.md stage 2): the kuka2016 datasets'
# DataRecord log becomes one MCAP trial, their Jahmm files the labelled sequences.


rule import_datarecord:
    input:
        kuka2016_file,
    output:
        "raw/{dataset}/datarecord.mcap",
    log:
        "logs/import/{dataset}_datarecord.log",
    wildcard_constraints:
        dataset=one_of(KUKA2016),
    params:
        dataset=lambda w: dataset_json(w.dataset),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline import-datarecord --dataset {wildcards.dataset} --dataset-config {params.dataset:q}"
        " --input {input:q} --output {output:q} > {log:q} 2>&1"


rule import_sequences:
    input:
        kuka2016_sequence_files,
    output:
        "processed/{dataset}/sequences.parquet",
    log:
        "logs/import/{dataset}_sequences.log",
    wildcard_constraints:
        dataset=one_of(KUKA2016),
    params:
        dataset=lambda w: dataset_json(w.dataset),
        segment=lambda w: segment_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline import-jahmm --dataset {wildcards.dataset} --dataset-config {params.dataset:q}"
        " --segment-config {params.segment:q} --seed {params.seed} --output {output:q} > {log:q} 2>&1"
