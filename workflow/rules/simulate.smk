# The simulated testbed (DESIGN.md stage 1): one job per campaign writes its trials, one MCAP
# file each; progress (one line per trial) shows in the terminal and in the log.


rule simulate_campaign:
    output:
        directory(f"raw/{SIM}/{{campaign}}"),
    log:
        "logs/simulate/{campaign}.log",
    wildcard_constraints:
        campaign="train_impedance|train_rotation|train_translation|fast_rotation|slow_translation",
    params:
        name=SIM,
        sim=lambda w: sim_json(),
        seed=config["seed"],
        version=PIPELINE_VERSION,
    conda:
        ENV
    shell:
        "pipeline -v simulate --campaign {wildcards.campaign} --out-dir {output:q} --dataset {params.name}"
        " --sim-config {params.sim:q} --seed {params.seed} 2>&1 | tee {log:q}"
