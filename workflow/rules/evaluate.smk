# Recognizers in the loop and offline, metrics and t-tests (DESIGN.md stages 6–7; Tables 5–24).


rule fit_switchfunc:
    input:
        switchfunc_frames,
    output:
        SWITCHFUNC_PARAMS,
    log:
        "logs/evaluate/fit_switchfunc.log",
    params:
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline fit-switchfunc --frames {input:q} --output {output:q} > {log:q} 2>&1"


# One job per method runs its three evaluation campaigns (and, below, ingests and replays them):
# the stages stay separate, the process start and imports are paid once per method.


rule simulate_closed_loop:
    input:
        switchfunc=SWITCHFUNC_PARAMS,
        models=method_models,
    output:
        [directory(f"raw/{SIM}/{campaign}/{{method}}") for campaign in EVAL_CAMPAIGNS],
    log:
        "logs/simulate/closed_loop_{method}.log",
    wildcard_constraints:
        method="|".join(METHODS),
    params:
        campaigns=" ".join(EVAL_CAMPAIGNS),
        sim=lambda w: sim_json(),
        dataset=lambda w: dataset_json(SIM),
        name=SIM,
        root=lambda w: models_root(SIM),
        recognizers=lambda w: recognizer_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline -v closed-loop --campaign {params.campaigns} --method {wildcards.method} --out-dir {output:q}"
        " --sim-config {params.sim:q} --seed {params.seed} --dataset {params.name} --dataset-config {params.dataset:q}"
        " --recognizer-config {params.recognizers:q} --models-root {params.root:q}"
        " --switchfunc {input.switchfunc:q} 2>&1 | tee {log:q}"


rule ingest_closed_loop:
    input:
        [f"raw/{SIM}/{campaign}/{{method}}" for campaign in EVAL_CAMPAIGNS],
    output:
        [f"processed/{SIM}/{campaign}/{{method}}/frames.parquet" for campaign in EVAL_CAMPAIGNS],
    log:
        f"logs/ingest/{SIM}_closed_loop_{{method}}.log",
    wildcard_constraints:
        method="|".join(METHODS),
    params:
        dataset=lambda w: dataset_json(SIM),
        name=SIM,
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline ingest --dataset {params.name} --dataset-config {params.dataset:q}"
        " --input-dir {input:q} --output {output:q} > {log:q} 2>&1"


rule replay_closed_loop:
    input:
        frames=[f"processed/{SIM}/{campaign}/{{method}}/frames.parquet" for campaign in EVAL_CAMPAIGNS],
        switchfunc=SWITCHFUNC_PARAMS,
        models=method_models,
    output:
        [f"{EVAL}/closed_loop/{campaign}/{{method}}.parquet" for campaign in EVAL_CAMPAIGNS],
    log:
        "logs/replay/closed_loop_{method}.log",
    wildcard_constraints:
        method="|".join(METHODS),
    params:
        root=lambda w: models_root(SIM),
        recognizers=lambda w: recognizer_json(),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline replay --frames {input.frames:q} --methods {wildcards.method} --output {output:q}"
        " --recognizer-config {params.recognizers:q} --models-root {params.root:q}"
        " --switchfunc {input.switchfunc:q} > {log:q} 2>&1"


rule replay_fixed:
    input:
        frames=f"processed/{SIM}/{{campaign}}/frames.parquet",
        switchfunc=SWITCHFUNC_PARAMS,
        models=all_model_inputs,
    output:
        f"{EVAL}/fixed/{{campaign}}.parquet",
    log:
        "logs/replay/fixed_{campaign}.log",
    wildcard_constraints:
        campaign="fast_rotation|slow_translation",
    params:
        methods=" ".join(METHODS),
        root=lambda w: models_root(SIM),
        recognizers=lambda w: recognizer_json(),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline replay --frames {input.frames:q} --methods {params.methods} --output {output:q}"
        " --recognizer-config {params.recognizers:q} --models-root {params.root:q}"
        " --switchfunc {input.switchfunc:q} > {log:q} 2>&1"


rule evaluate_closed_loop:
    input:
        predictions=closed_loop_predictions,
        frames=closed_loop_frames,
    output:
        metrics=f"{EVAL}/closed_loop_metrics.parquet",
        latencies=f"{EVAL}/closed_loop_latencies.parquet",
        tests=f"{EVAL}/closed_loop_tests.parquet",
    log:
        "logs/evaluate/closed_loop.log",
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


use rule evaluate_closed_loop as evaluate_fixed with:
    input:
        predictions=expand(f"{EVAL}/fixed/{{campaign}}.parquet", campaign=FIXED_CAMPAIGNS),
        frames=fixed_frames,
    output:
        metrics=f"{EVAL}/fixed_metrics.parquet",
        latencies=f"{EVAL}/fixed_latencies.parquet",
        tests=f"{EVAL}/fixed_tests.parquet",
    log:
        "logs/evaluate/fixed.log",


rule eval_tables:
    input:
        closed_metrics=rules.evaluate_closed_loop.output.metrics,
        closed_latencies=rules.evaluate_closed_loop.output.latencies,
        closed_tests=rules.evaluate_closed_loop.output.tests,
        fixed_metrics=rules.evaluate_fixed.output.metrics,
        fixed_tests=rules.evaluate_fixed.output.tests,
        speed_frames=[f for f in closed_loop_frames() if "eval_combined" not in f] + fixed_frames(),
        switchfunc=SWITCHFUNC_PARAMS,
        cv_variant=[selection_file(SIM, CV_METHOD)] if CV_METHOD in METHODS else [],
    output:
        eval_table_files(),
    log:
        "logs/tables/evaluation.log",
    params:
        cv_variant=lambda w, input: option("--cv-variant", *input.cv_variant),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline eval-tables --out-dir reports/tables --closed-metrics {input.closed_metrics:q}"
        " --closed-latencies {input.closed_latencies:q} --closed-tests {input.closed_tests:q}"
        " --fixed-metrics {input.fixed_metrics:q} --fixed-tests {input.fixed_tests:q}"
        " --speed-frames {input.speed_frames:q} --switchfunc {input.switchfunc:q} {params.cv_variant} > {log:q} 2>&1"


# A kuka2016 dataset's log replayed with its own models and the thesis' SwitchFunc, against the
# decisions its program took online.
rule replay_datarecord:
    input:
        frames="processed/{dataset}/frames.parquet",
        models=lambda w: model_inputs(w.dataset, "2HMMs_RotTra") + (model_inputs(w.dataset, CV_METHOD) if w.dataset == REAL else []),
    output:
        "processed/{dataset}/eval/predictions.parquet",
    log:
        "logs/replay/{dataset}.log",
    wildcard_constraints:
        dataset=one_of(KUKA2016),
    params:
        # The fifth method is chosen on the reference's windows, so only the reference replays it.
        methods=lambda w: "2HMMs_RotTra SwitchFunc" + (f" {CV_METHOD}" if w.dataset == REAL else ""),
        root=lambda w: models_root(w.dataset),
        recognizers=lambda w: recognizer_json(),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline replay --frames {input.frames:q} --methods {params.methods} --output {output:q}"
        " --recognizer-config {params.recognizers:q} --models-root {params.root:q}"
        " --switchfunc-thesis > {log:q} 2>&1"


rule replay_agreement_table:
    input:
        "processed/{dataset}/eval/predictions.parquet",
    output:
        multiext("reports/tables/table_replay_agreement_{dataset}", ".md", ".tex", ".csv"),
    log:
        "logs/tables/replay_agreement_{dataset}.log",
    wildcard_constraints:
        dataset=one_of(KUKA2016),
    params:
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline replay-table --predictions {input:q} --out-dir reports/tables --dataset {wildcards.dataset} > {log:q} 2>&1"


rule identify_robot:
    input:
        frames=f"processed/{REAL}/frames.parquet",
        # the log's ticks in the real test split's windows are left out of the identification
        real=f"processed/{REAL}/sequences.parquet",
    output:
        json=f"processed/{REAL}/robot_identification.json",
        table=multiext("reports/tables/table_robot_identification", ".md", ".tex", ".csv"),
    log:
        f"logs/identify/{REAL}.log",
    params:
        stem=lambda w, output: output.table[0][: -len(".md")],
        sim=lambda w: sim_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline identify --frames {input.frames:q} --real-sequences {input.real:q} --output {output.json:q}"
        " --table-stem {params.stem:q} --sim-config {params.sim:q} --seed {params.seed} > {log:q} 2>&1"
