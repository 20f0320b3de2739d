# Intent recognition in human-robot co-manipulation: the workflow's entry point.
# Stages in order (DESIGN.md): simulate, import → ingest → segment → train/select (replay, report follow).
from snakemake.utils import min_version

min_version("9.2")


configfile: "workflow/config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/import.smk"
include: "workflow/rules/ingest.smk"
include: "workflow/rules/segment.smk"
include: "workflow/rules/train.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/crosssubject.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/validate.smk"
include: "workflow/rules/variants.smk"
include: "workflow/rules/recorded.smk"


onerror:
    # each failed job's one-line error where the user looks, and nothing kept that was built from its outputs
    from pipeline.failures import after_failure

    after_failure(log)


rule all:
    input:
        all_targets(),
        rules.evaluate_cross_subject.output,
        rules.validate_sim.output if kuka2016_enabled() else [],
        rules.select_variants.output if kuka2016_enabled() else [],
        rules.select_families.output if kuka2016_enabled() else [],
    default_target: True
