# Is the simulation real enough? The simulated windows held against the real windows of the reference
# kuka2016 dataset (REAL), the verdict on its test split; only when it is present.


rule validate_sim:
    input:
        sim=f"processed/{SIM}/sequences.parquet",
        real=f"processed/{REAL}/sequences.parquet",
        subjects=expand("processed/crosssubject/{subject}/sequences.parquet", subject=CROSSSUBJECT_SUBJECTS),
    output:
        json="processed/validation/sim_validation.json",
        tables=multiext("reports/tables/table_sim_validation", ".md", ".tex", ".csv")
        + multiext("reports/tables/table_sim_validation_verdict", ".md", ".tex", ".csv")
        + multiext("reports/tables/table_sim_validation_statistics", ".md", ".tex", ".csv"),
        figure=multiext("reports/figures/figure_sim_validation", ".png", ".svg"),
    log:
        "logs/validate/sim_validation.log",
    params:
        states=" ".join(str(n) for n in config["hmm"]["grids"]["rottra"]["states"]),
        hmm=lambda w: hmm_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline validate-sim --sim-sequences {input.sim:q} --real-sequences {input.real:q} --output {output.json:q}"
        " --table-dir reports/tables --figure-stem reports/figures/figure_sim_validation --states {params.states}"
        " --hmm-config {params.hmm:q} --seed {params.seed} --subject-sequences {input.subjects:q} > {log:q} 2>&1"


# The hand's lift while moving, fitted through the simulation (its own people) to the real windows' Ty level.
rule fit_lift:
    input:
        real=f"processed/{REAL}/sequences.parquet",
    output:
        "processed/validation/lift_fit.json",
    log:
        "logs/validate/lift_fit.log",
    params:
        sim=lambda w: sim_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline fit-lift --sim-config {params.sim:q} --real-sequences {input.real:q} --seed {params.seed}"
        " --output {output:q} > {log:q} 2>&1"


# Where each value of the simulated person and sensor comes from, beside what the real log and the
# real training windows give for it.
rule calibration_table:
    input:
        identification=f"processed/{REAL}/robot_identification.json",
        real=f"processed/{REAL}/sequences.parquet",
        lift="processed/validation/lift_fit.json",
    output:
        multiext("reports/tables/table_sim_calibration", ".md", ".tex", ".csv"),
    log:
        "logs/validate/calibration.log",
    params:
        sim=lambda w: sim_json(),
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline calibration-table --sim-config {params.sim:q} --identification {input.identification:q}"
        " --real-sequences {input.real:q} --lift-fit {input.lift:q} --table-stem reports/tables/table_sim_calibration"
        " > {log:q} 2>&1"
