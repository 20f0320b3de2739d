# What a reviewer opens (DESIGN.md stage 8): Rerun recordings, figures, the HTML report.


rule record_closed_loop:
    input:
        mcaps=[f"raw/{SIM}/{campaign}/{{method}}" for campaign in EVAL_CAMPAIGNS],
        frames=[f"processed/{SIM}/{campaign}/{{method}}/frames.parquet" for campaign in EVAL_CAMPAIGNS],
        predictions=[f"{EVAL}/closed_loop/{campaign}/{{method}}.parquet" for campaign in EVAL_CAMPAIGNS],
    output:
        [directory(f"reports/rerun/{campaign}/{{method}}") for campaign in EVAL_CAMPAIGNS],
    log:
        "logs/report/rerun_closed_loop_{method}.log",
    wildcard_constraints:
        method="|".join(METHODS),
    params:
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline record --mcap-dir {input.mcaps:q} --frames {input.frames:q} --predictions {input.predictions:q}"
        " --method {wildcards.method} --out-dir {output:q} > {log:q} 2>&1"


rule record_fixed:
    input:
        mcaps=f"raw/{SIM}/{{campaign}}",
        frames=f"processed/{SIM}/{{campaign}}/frames.parquet",
        predictions=f"{EVAL}/fixed/{{campaign}}.parquet",
    output:
        [directory(f"reports/rerun/{{campaign}}/{method}") for method in METHODS],
    log:
        "logs/report/rerun_{campaign}.log",
    wildcard_constraints:
        campaign="fast_rotation|slow_translation",
    params:
        methods=" ".join(METHODS),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline record --mcap-dir {input.mcaps:q} --frames {input.frames:q} --predictions {input.predictions:q}"
        " --method {params.methods} --out-dir {output:q} > {log:q} 2>&1"


rule record_datarecord:
    input:
        mcaps="raw/{dataset}/datarecord.mcap",
        frames="processed/{dataset}/frames.parquet",
        predictions="processed/{dataset}/eval/predictions.parquet",
    output:
        directory("reports/rerun/{dataset}"),
    log:
        "logs/report/rerun_{dataset}.log",
    wildcard_constraints:
        dataset=one_of(KUKA2016),
    params:
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline record --mcaps {input.mcaps:q} --frames {input.frames:q} --predictions {input.predictions:q}"
        " --method 2HMMs_RotTra --out-dir {output:q} > {log:q} 2>&1"


rule draw_figures:
    input:
        frames=[f"processed/{SIM}/{campaign}/4HMMs/frames.parquet" for campaign in EVAL_CAMPAIGNS],
        predictions=expand(f"{EVAL}/closed_loop/{{campaign}}/4HMMs.parquet", campaign=EVAL_CAMPAIGNS),
        metrics=[f"{EVAL}/closed_loop_metrics.parquet", f"{EVAL}/fixed_metrics.parquet"],
        fast_slow_frames=fixed_frames(),
        fast_slow_predictions=expand(f"{EVAL}/fixed/{{campaign}}.parquet", campaign=FIXED_CAMPAIGNS),
        latencies=f"{EVAL}/closed_loop_latencies.parquet",
        welch=f"{EVAL}/closed_loop_tests.parquet",
        welch_fast_slow=f"{EVAL}/fixed_tests.parquet",
        grid_4=grid_cells(SIM, "2HMMs_OnlyImp"),
        grid_8=grid_cells(SIM, "2HMMs_RotTra"),
        grid_12=grid_cells(SIM, "4HMMs"),
        selection_4=selection_file(SIM, "2HMMs_OnlyImp"),
        selection_8=selection_file(SIM, "2HMMs_RotTra"),
        selection_12=selection_file(SIM, "4HMMs"),
        grid_real=grid_cells(REAL, "2HMMs_RotTra") if REAL else [],
        selection_real=selection_file(REAL, "2HMMs_RotTra") if REAL else [],
    output:
        [report(f, category="Figures", caption="../report/figures.rst") if f.endswith(".png") else f for f in figure_files()],
    log:
        "logs/report/figures.log",
    params:
        real=lambda w, input: options(("--grid-real", input.grid_real), ("--selection-real", input.selection_real),
                                      ("--real-name", [REAL] if input.grid_real else [])),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline figures --out-dir reports/figures --frames {input.frames:q} --predictions {input.predictions:q}"
        " --metrics {input.metrics:q} --fast-slow-frames {input.fast_slow_frames:q}"
        " --fast-slow-predictions {input.fast_slow_predictions:q} --latencies {input.latencies:q}"
        " --welch {input.welch:q} --welch-fast-slow {input.welch_fast_slow:q}"
        " --grid-4 {input.grid_4:q} --grid-8 {input.grid_8:q} --grid-12 {input.grid_12:q}"
        " --selection-4 {input.selection_4:q} --selection-8 {input.selection_8:q} --selection-12 {input.selection_12:q}"
        " {params.real} > {log:q} 2>&1"


# What this run finds: every claim of the thesis' chapters 4–5 against this run's tests, with a verdict.
rule findings:
    input:
        closed_metrics=rules.evaluate_closed_loop.output.metrics,
        closed_tests=rules.evaluate_closed_loop.output.tests,
        fixed_metrics=rules.evaluate_fixed.output.metrics,
        fixed_tests=rules.evaluate_fixed.output.tests,
        switchfunc=SWITCHFUNC_PARAMS,
        real_cells=grid_cells(REAL, "2HMMs_RotTra") if REAL else [],
        real_predictions=[f"processed/{REAL}/eval/predictions.parquet"] if REAL else [],
    output:
        findings_files(),
    log:
        "logs/tables/findings.log",
    params:
        real=lambda w, input: options(("--real-cells", input.real_cells), ("--real-predictions", input.real_predictions),
                                      ("--real-name", [REAL] if input.real_cells else [])),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline findings --out-dir reports/tables --closed-metrics {input.closed_metrics:q}"
        " --closed-tests {input.closed_tests:q} --fixed-metrics {input.fixed_metrics:q} --fixed-tests {input.fixed_tests:q}"
        " --switchfunc {input.switchfunc:q} {params.real} > {log:q} 2>&1"


rule write_report:
    input:
        tables=eval_table_files() + findings_files() + grid_targets(SIM, [4, 8, 12]),
        figures=figure_files(),
        rerun=rerun_dirs(),
        kuka2016=reference_products() + [t for name in KUKA2016 for t in kuka2016_targets(name)],
        crosssubject=rules.evaluate_cross_subject.output,
        recorded=[t for name in studied_datasets() for t in study_targets(name)],
    output:
        report("reports/report.html", category="Report", caption="../report/report.rst"),
    log:
        "logs/report/report.log",
    params:
        config=lambda w: config_json(),
        real=lambda w: options(("--real-frames", [f"processed/{REAL}/frames.parquet"] if REAL else []),
                               ("--reference", [REAL] if REAL else [])),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline report --output {output:q} --tables-dir reports/tables --figures-dir reports/figures"
        " --rerun-dir reports/rerun --config-json {params.config:q} {params.real} > {log:q} 2>&1"
