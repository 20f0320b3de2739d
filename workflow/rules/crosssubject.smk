# Cross-subject evaluation (pipeline/studies/crosssubject.py): a campaign of its own with
# crosssubject.subjects simulated people, each with training trials in the three robot modes, through
# the simulate → ingest → segment stages (one split per subject), then leave-one-subject-out against
# within-subject training for every method → table_cross_subject, figure_cross_subject. All subjects
# are simulated in one job and ingested in one (a job per subject would spend ~1.5 s importing MuJoCo each).


rule simulate_subjects:
    output:
        [directory(f"raw/crosssubject/{subject}") for subject in CROSSSUBJECT_SUBJECTS],
    log:
        "logs/simulate/crosssubject.log",
    params:
        subjects=CROSSSUBJECT_SUBJECTS,
        sim=lambda w: sim_json(),
        crosssubject=lambda w: json.dumps(config["crosssubject"], sort_keys=True),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline -v simulate-subjects --subject {params.subjects} --out-dir {output:q} --sim-config {params.sim:q}"
        " --crosssubject-config {params.crosssubject:q} --seed {params.seed} > {log:q} 2>&1"


rule ingest_subjects:
    input:
        expand("raw/crosssubject/{subject}", subject=CROSSSUBJECT_SUBJECTS),
    output:
        expand("processed/crosssubject/{subject}/frames.parquet", subject=CROSSSUBJECT_SUBJECTS),
    log:
        "logs/ingest/crosssubject.log",
    params:
        dataset=lambda w: dataset_json(SIM),
        name=SIM,
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline ingest --dataset {params.name} --dataset-config {params.dataset:q}"
        " --input-dir {input:q} --output {output:q} > {log:q} 2>&1"


rule segment_subject:
    input:
        "processed/crosssubject/{subject}/frames.parquet",
    output:
        "processed/crosssubject/{subject}/sequences.parquet",
    log:
        "logs/segment/crosssubject_{subject}.log",
    wildcard_constraints:
        subject=r"s\d\d",
    params:
        segment=lambda w: segment_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline segment --segment-config {params.segment:q} --seed {params.seed}"
        " --inputs {input:q} --output {output:q} > {log:q} 2>&1"


rule evaluate_cross_subject:
    input:
        sequences=expand("processed/crosssubject/{subject}/sequences.parquet", subject=CROSSSUBJECT_SUBJECTS),
        frames=expand("processed/crosssubject/{subject}/frames.parquet", subject=CROSSSUBJECT_SUBJECTS),
        selections=[selection_file(SIM, method) for method in GRID_TABLES.values()],
    output:
        results="processed/crosssubject/cross_subject.parquet",
        table=multiext("reports/tables/table_cross_subject", ".md", ".tex", ".csv"),
        figure=multiext("reports/figures/figure_cross_subject", ".png", ".svg"),
    log:
        "logs/evaluate/cross_subject.log",
    params:
        hmm=lambda w: hmm_json(),
        recognizers=lambda w: recognizer_json(),
        sim=lambda w: sim_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline -v cross-subject --sequences {input.sequences:q} --frames {input.frames:q}"
        " --selection {input.selections:q} --output {output.results:q}"
        " --table-stem reports/tables/table_cross_subject --figure-stem reports/figures/figure_cross_subject"
        " --hmm-config {params.hmm:q} --recognizer-config {params.recognizers:q} --sim-config {params.sim:q}"
        " --seed {params.seed} > {log:q} 2>&1"
