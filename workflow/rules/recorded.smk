# The study of a labelled recorded dataset (config datasets.<name>.study): its own
# grids (Tables 8, 12 on its windows, through train.smk's rules), SwitchFunc fitted on its train-split
# trials, then every listed method replayed over its test-split trials (the trials its own models never
# saw) with its own models and/or the simulation's (sim-to-real), evaluated against its labels, and
# tabled as table_replay_{accuracy,switches,tests,latency}_<source>_<dataset>.


rule fit_switchfunc_recorded:
    input:
        frames="processed/{dataset}/frames.parquet",
        sequences="processed/{dataset}/sequences.parquet",
    output:
        "processed/{dataset}/models/SwitchFunc/params.json",
    log:
        "logs/fit/switchfunc_{dataset}.log",
    wildcard_constraints:
        dataset=one_of(studied_datasets()),
    params:
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline fit-switchfunc --frames {input.frames:q} --output {output:q} --split-of {input.sequences:q}"
        " --split train > {log:q} 2>&1"


rule replay_recorded:
    input:
        frames="processed/{dataset}/frames.parquet",
        sequences="processed/{dataset}/sequences.parquet",
        models=study_model_inputs,
    output:
        "processed/{dataset}/eval/{source}/predictions.parquet",
    log:
        "logs/replay/{dataset}_{source}.log",
    wildcard_constraints:
        dataset=one_of(studied_datasets()),
        source="own|sim",
    params:
        methods=lambda w: " ".join(study_methods(w.dataset, w.source)),
        root=lambda w: models_root(w.dataset if w.source == "own" else SIM),
        switchfunc=lambda w: option("--switchfunc", *[study_switchfunc(w.dataset, w.source)]
                                    if "SwitchFunc" in study_methods(w.dataset, w.source) else []),
        recognizers=lambda w: recognizer_json(),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline replay --frames {input.frames:q} --methods {params.methods} --output {output:q}"
        " --recognizer-config {params.recognizers:q} --models-root {params.root:q} {params.switchfunc}"
        " --split-of {input.sequences:q} --split test > {log:q} 2>&1"


rule evaluate_recorded:
    input:
        predictions="processed/{dataset}/eval/{source}/predictions.parquet",
        frames="processed/{dataset}/frames.parquet",
    output:
        metrics="processed/{dataset}/eval/{source}/metrics.parquet",
        latencies="processed/{dataset}/eval/{source}/latencies.parquet",
        tests="processed/{dataset}/eval/{source}/tests.parquet",
    log:
        "logs/evaluate/{dataset}_{source}.log",
    wildcard_constraints:
        dataset=one_of(studied_datasets()),
        source="own|sim",
    params:
        hold=config["metrics"]["hold_s"],
        alpha=config["metrics"]["alpha"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline evaluate --predictions {input.predictions:q} --frames {input.frames:q} --metrics {output.metrics:q}"
        " --latencies {output.latencies:q} --tests {output.tests:q} --hold-s {params.hold} --alpha {params.alpha}"
        " > {log:q} 2>&1"


rule recorded_tables:
    input:
        metrics="processed/{dataset}/eval/{source}/metrics.parquet",
        latencies="processed/{dataset}/eval/{source}/latencies.parquet",
        tests="processed/{dataset}/eval/{source}/tests.parquet",
    output:
        [f"reports/tables/table_{t}_{{source}}_{{dataset}}{ext}" for t in STUDY_TABLES for ext in (".md", ".tex", ".csv")],
    log:
        "logs/tables/replay_{source}_{dataset}.log",
    wildcard_constraints:
        dataset=one_of(studied_datasets()),
        source="own|sim",
    params:
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline recorded-tables --metrics {input.metrics:q} --latencies {input.latencies:q} --tests {input.tests:q}"
        " --out-dir reports/tables --dataset {wildcards.dataset} --source {wildcards.source} > {log:q} 2>&1"


rule record_recorded:
    input:
        trials=recorded_trials,
        frames="processed/{dataset}/frames.parquet",
        sequences="processed/{dataset}/sequences.parquet",
        predictions="processed/{dataset}/eval/{source}/predictions.parquet",
    output:
        directory("reports/rerun/{dataset}/{source}"),
    log:
        "logs/report/rerun_{dataset}_{source}.log",
    wildcard_constraints:
        dataset=one_of(studied_datasets()),
        source="own|sim",
    params:
        methods=lambda w: " ".join(study_methods(w.dataset, w.source)),
        out_dirs=lambda w, output: " ".join(f"{output[0]}/{m}" for m in study_methods(w.dataset, w.source)),
        dataset=lambda w: dataset_json(w.dataset),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline record --mcaps {input.trials:q} --frames {input.frames:q} --predictions {input.predictions:q}"
        " --method {params.methods} --out-dir {params.out_dirs} --dataset {wildcards.dataset}"
        " --dataset-config {params.dataset:q} --split-of {input.sequences:q} --split test > {log:q} 2>&1"
