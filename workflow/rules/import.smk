# Recorded data in other formats → MCAP trials or sequences (DESIGN.md stage 2).


rule import_datarecord:
    input:
        kuka2016_file("datarecord") if "kuka2016" in config["datasets"] else [],
    output:
        "raw/kuka2016/datarecord.mcap",
    log:
        "logs/import/kuka2016_datarecord.log",
    params:
        dataset=lambda w: dataset_json("kuka2016"),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline import-datarecord --dataset kuka2016 --dataset-config {params.dataset:q}"
        " --input {input:q} --output {output:q} > {log:q} 2>&1"


rule import_sequences:
    input:
        kuka2016_sequence_files if "kuka2016" in config["datasets"] else [],
    output:
        "processed/kuka2016/sequences.parquet",
    log:
        "logs/import/kuka2016_sequences.log",
    params:
        dataset=lambda w: dataset_json("kuka2016"),
        segment=lambda w: segment_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline import-jahmm --dataset kuka2016 --dataset-config {params.dataset:q}"
        " --segment-config {params.segment:q} --seed {params.seed} --output {output:q} > {log:q} 2>&1"
