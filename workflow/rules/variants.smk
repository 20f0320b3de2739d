# Beyond the thesis on real data: recognizer variants on the kuka2016
# windows of the reference kuka2016 dataset (REAL), chosen by grouped cross-validation on the train split, scored once on the test split;
# only when the real data are present.


rule select_variants:
    input:
        f"processed/{REAL}/sequences.parquet",
    output:
        json=f"processed/{REAL}/variants.json",
        table=multiext(f"reports/tables/table_variants_{REAL}", ".md", ".tex", ".csv"),
        figure=multiext(f"reports/figures/figure_variants_window_{REAL}", ".png", ".svg"),
    log:
        f"logs/variants/{REAL}.log",
    params:
        name=REAL,
        hmm=lambda w: hmm_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline select-variants --sequences {input:q} --output {output.json:q}"
        " --table-stem reports/tables/table_variants_{params.name} --figure-stem reports/figures/figure_variants_window_{params.name}"
        " --dataset {params.name} --hmm-config {params.hmm:q} --seed {params.seed} > {log:q} 2>&1"


# Beyond the HMM pair on the same real windows: other classifier families (pipeline.studies.families),
# chosen by the variants' grouped cross-validation on the train split, scored once on the test split.
rule select_families:
    input:
        f"processed/{REAL}/sequences.parquet",
    output:
        json=f"processed/{REAL}/families.json",
        table=multiext(f"reports/tables/table_families_{REAL}", ".md", ".tex", ".csv"),
        figure=multiext(f"reports/figures/figure_families_window_{REAL}", ".png", ".svg"),
    log:
        f"logs/variants/families_{REAL}.log",
    params:
        name=REAL,
        hmm=lambda w: hmm_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline select-families --sequences {input:q} --output {output.json:q}"
        " --table-stem reports/tables/table_families_{params.name} --figure-stem reports/figures/figure_families_window_{params.name}"
        " --dataset {params.name} --hmm-config {params.hmm:q} --seed {params.seed} > {log:q} 2>&1"


# The selected variant as the fifth method: fitted on each dataset's train
# split of rotation- and translation-mode windows, as 2HMMs_RotTra is.


rule train_variant:
    input:
        variants=f"processed/{REAL}/variants.json",
        sequences="processed/{dataset}/sequences.parquet",
    output:
        multiext(f"processed/{{dataset}}/models/{CV_METHOD}/", "rotation.json", "translation.json", "rule.json",
                 "selection.json"),
    log:
        f"logs/train/{{dataset}}/{CV_METHOD}.log",
    wildcard_constraints:
        dataset=one_of([SIM] + KUKA2016),
    params:
        out_dir=lambda w, output: str(Path(output[0]).parent),
        hmm=lambda w: hmm_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline train-variant --variants {input.variants:q} --sequences {input.sequences:q} --out-dir {params.out_dir:q}"
        " --hmm-config {params.hmm:q} --seed {params.seed} > {log:q} 2>&1"
