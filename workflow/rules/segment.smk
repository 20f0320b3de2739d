# Frames → labelled fixed-length sequences with a per-trial split (DESIGN.md stage 4).
# (A kuka2016 dataset's sequences come from its Jahmm files, see import.smk.)


rule segment_recorded:
    input:
        "processed/{dataset}/frames.parquet",
    output:
        "processed/{dataset}/sequences.parquet",
    log:
        "logs/segment/{dataset}.log",
    wildcard_constraints:
        dataset=one_of(recorded_datasets()),
    params:
        segment=lambda w: segment_json(),
        seed=config["seed"],
        test_trials=lambda w: test_trials_args(w.dataset),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline segment --segment-config {params.segment:q} --seed {params.seed} {params.test_trials}"
        " --inputs {input:q} --output {output:q} > {log:q} 2>&1"


rule segment_sim:
    input:
        sim_training_frames,
    output:
        f"processed/{SIM}/sequences.parquet",
    log:
        f"logs/segment/{SIM}.log",
    params:
        segment=lambda w: segment_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline segment --segment-config {params.segment:q} --seed {params.seed}"
        " --inputs {input:q} --output {output:q} > {log:q} 2>&1"


rule segment_sim_length:
    input:
        sim_training_frames,
    output:
        f"processed/{SIM}/sequences_L{{length}}.parquet",
    log:
        f"logs/segment/{SIM}_L{{length}}.log",
    wildcard_constraints:
        length=r"\d+",
    params:
        segment=lambda w: segment_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline segment --segment-config {params.segment:q} --seed {params.seed} --window {wildcards.length}"
        " --inputs {input:q} --output {output:q} > {log:q} 2>&1"
