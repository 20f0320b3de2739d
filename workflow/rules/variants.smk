# Beyond the thesis on real data (issue 17, items 1 and 2): recognizer variants on the kuka2016
# windows, chosen by grouped cross-validation on the train split, scored once on the test split;
# only when the real data are present.


rule select_variants:
    input:
        "processed/kuka2016/sequences.parquet",
    output:
        json="processed/kuka2016/variants.json",
        table=multiext("reports/tables/table_variants_kuka2016", ".md", ".tex", ".csv"),
        figure=multiext("reports/figures/figure_variants_window_kuka2016", ".png", ".svg"),
    log:
        "logs/variants/kuka2016.log",
    params:
        hmm=lambda w: hmm_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline select-variants --sequences {input:q} --output {output.json:q}"
        " --table-stem reports/tables/table_variants_kuka2016 --figure-stem reports/figures/figure_variants_window_kuka2016"
        " --dataset kuka2016 --hmm-config {params.hmm:q} --seed {params.seed} > {log:q} 2>&1"


# The selected variant as the fifth method (issue 17, item 3): fitted on each dataset's train
# split of rotation- and translation-mode windows, as 2HMMs_RotTra is.


rule train_variant:
    input:
        variants="processed/kuka2016/variants.json",
        sequences="processed/{dataset}/sequences.parquet",
    output:
        multiext(f"processed/{{dataset}}/models/{CV_METHOD}/", "rotation.json", "translation.json", "rule.json",
                 "selection.json"),
    log:
        f"logs/train/{{dataset}}/{CV_METHOD}.log",
    wildcard_constraints:
        dataset="[a-z0-9]+",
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


use rule train_variant as train_variant_sim with:
    input:
        variants="processed/kuka2016/variants.json",
        sequences="processed/sim/sequences.parquet",
    output:
        multiext(f"processed/models/{CV_METHOD}/", "rotation.json", "translation.json", "rule.json", "selection.json"),
    log:
        f"logs/train/sim/{CV_METHOD}.log",
    params:
        out_dir=lambda w, output: str(Path(output[0]).parent),
        hmm=lambda w: hmm_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
