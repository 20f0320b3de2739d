# HMM training and model selection (DESIGN.md stage 5): one job per grid column (every number of
# states of one window length or mode), then selection and the thesis-style table of each grid.
# Each cell is trained on its own from the seed, so `pipeline train-grid --states <n>` reproduces
# one cell alone; a job per column only saves the process start and imports per cell.


rule train_grid_onlyimp:
    input:
        lambda w: grid_sequences(w.dataset, "2HMMs_OnlyImp", w.column),
    output:
        column_cells("2HMMs_OnlyImp"),
    log:
        "logs/train/{dataset}/2HMMs_OnlyImp/{column}.log",
    params:
        method="2HMMs_OnlyImp",
        states=lambda w: " ".join(str(n) for n in grid_states("2HMMs_OnlyImp")),
        out_root=lambda w: f"processed/{w.dataset}/grid/2HMMs_OnlyImp/{w.column}",
        hmm=lambda w: hmm_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline train-grid --sequences {input:q} --out-root {params.out_root:q} --method {params.method}"
        " --column {wildcards.column} --states {params.states} --hmm-config {params.hmm:q} --seed {params.seed}"
        " > {log:q} 2>&1"


use rule train_grid_onlyimp as train_grid_rottra with:
    input:
        "processed/{dataset}/sequences.parquet",
    output:
        column_cells("2HMMs_RotTra"),
    log:
        "logs/train/{dataset}/2HMMs_RotTra/{column}.log",
    params:
        method="2HMMs_RotTra",
        states=lambda w: " ".join(str(n) for n in grid_states("2HMMs_RotTra")),
        out_root=lambda w: f"processed/{w.dataset}/grid/2HMMs_RotTra/{w.column}",
        hmm=lambda w: hmm_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,


use rule train_grid_onlyimp as train_grid_fourhmms with:
    input:
        "processed/{dataset}/sequences.parquet",
    output:
        column_cells("4HMMs"),
    log:
        "logs/train/{dataset}/4HMMs/{column}.log",
    params:
        method="4HMMs",
        states=lambda w: " ".join(str(n) for n in grid_states("4HMMs")),
        out_root=lambda w: f"processed/{w.dataset}/grid/4HMMs/{w.column}",
        hmm=lambda w: hmm_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,


rule select_models:
    input:
        lambda w: grid_cells(w.dataset, w.method),
    output:
        "processed/{dataset}/models/{method}/selection.json",
    log:
        "logs/select/{dataset}/{method}.log",
    wildcard_constraints:
        method="|".join(GRID_METHODS.values()),
    params:
        out_dir=lambda w: f"processed/{w.dataset}/models/{w.method}",
        rule=config["hmm"]["selection_rule"],
        per_column=lambda w: "--per-column" if GRID_OF_METHOD[w.method].per_column else "",
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline select-models --cells {input:q} --out-dir {params.out_dir:q} --rule {params.rule}"
        " {params.per_column} > {log:q} 2>&1"


rule grid_table:
    input:
        cells=lambda w: grid_cells(w.dataset, GRID_TABLES[int(w.number)]),
        selection=lambda w: selection_file(w.dataset, GRID_TABLES[int(w.number)]),
    output:
        multiext("reports/tables/table_{number}_{slug}_{dataset}", ".md", ".tex", ".csv"),
    log:
        "logs/tables/table_{number}_{slug}_{dataset}.log",
    wildcard_constraints:
        number="04|08|12",
        slug="|".join(TABLE_SLUGS.values()),
        dataset=one_of([name for name in config["datasets"] if name != SIM]),
    params:
        stem=lambda w: f"reports/tables/table_{w.number}_{w.slug}_{w.dataset}",
        number=lambda w: int(w.number),
        note=lambda w: f"Data: {w.dataset} sequences.",
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline grid-table --cells {input.cells:q} --selection {input.selection:q} --table {params.number}"
        " --out-stem {params.stem:q} --note {params.note:q} > {log:q} 2>&1"


use rule grid_table as grid_table_sim with:
    input:
        cells=lambda w: grid_cells(SIM, GRID_TABLES[int(w.number)]),
        selection=lambda w: selection_file(SIM, GRID_TABLES[int(w.number)]),
    output:
        multiext("reports/tables/table_{number}_{slug}", ".md", ".tex", ".csv"),
    log:
        "logs/tables/table_{number}_{slug}.log",
    params:
        stem=lambda w: f"reports/tables/table_{w.number}_{w.slug}",
        number=lambda w: int(w.number),
        note="Data: simulated training campaigns (MuJoCo testbed).",
        version=PIPELINE_VERSION,
