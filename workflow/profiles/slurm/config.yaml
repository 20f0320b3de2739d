# SLURM profile: snakemake --workflow-profile workflow/profiles/slurm
# Needs the cluster extra: pip install -c constraints.txt -e ".[cluster]" (snakemake-executor-plugin-slurm).
# Tested by tests/cluster/test_slurm.py on a one-node SLURM (tests/cluster/start_slurm.sh): the small
# config's outputs through this profile are identical to a local run's. README, "Running on a cluster".
executor: slurm
jobs: 50
latency-wait: 60  # the cluster's shared file system may show a job's outputs late
rerun-triggers: [mtime, params, input, software-env, code]
# Jobs last seconds: check their state 10 s after submission, not the plugin's 40 s. The plugin asks
# sacct (slurmdbd) for job states; on a cluster without accounting add --slurm-status-command squeue.
slurm-init-seconds-before-status-checks: 10
# Your cluster's account and partition, when it needs them, e.g.:
#   slurm_account: mylab
#   slurm_partition: short
default-resources:
  mem_mb: 1000
  runtime: 10  # minutes
  cpus_per_task: 1
# Per rule, from measured peaks at version 0.7.0 (not redone since), the default config (workflow/config.yaml, ../shared beside),
# 76 jobs, run once locally and once through this profile on tests/cluster/start_slurm.sh's node, and
# once more locally with the cross-subject rules (87 jobs), by tests/cluster/measure_resources.py: a wrapper around every `pipeline` verb reads the verb's peak RSS
# from wait4 (ru_maxrss: the kernel's high-water mark, not sampled) and its wall time; inside a SLURM
# job the job's own Snakemake and shell add 187 MB (their VmHWM, the same for every rule).
#   mem_mb  = 2 x (the verb's largest peak of the runs + 187 MB), rounded up to 100 MB;
#   runtime = 10 x the longest wall time of the runs (a 2-core machine shared with other work, load
#             5-14, so up to 5x the CPU time), rounded up to 10 minutes, at least 10;
#   cpus_per_task = 1: every verb is one process, single-threaded (BLAS held to one thread where it
#             trains; CPU time <= wall time in every job).
# The comment on each line: the job's measured peak (verb + 187 MB) and its longest wall time.
# Rules the default run does not have (ingest_recorded, segment_recorded: your own MCAP datasets; any
# rule added since) take default-resources. A larger config (more trials per campaign) needs more:
# --set-resources <rule>:mem_mb=<MB> or <rule>:runtime=<minutes>.
set-resources:
  calibration_table:      {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 391 MB,   6.0 s
  draw_figures:           {mem_mb: 1000, runtime: 10, cpus_per_task: 1}  # 465 MB,  22.1 s
  eval_tables:            {mem_mb: 1000, runtime: 10, cpus_per_task: 1}  # 474 MB,   5.4 s
  evaluate_closed_loop:   {mem_mb: 1100, runtime: 10, cpus_per_task: 1}  # 513 MB,  11.5 s
  evaluate_cross_subject: {mem_mb: 1100, runtime: 10, cpus_per_task: 1}  # 509 MB,  50.7 s
  evaluate_fixed:         {mem_mb:  900, runtime: 10, cpus_per_task: 1}  # 427 MB,  22.4 s
  fit_switchfunc:         {mem_mb:  900, runtime: 10, cpus_per_task: 1}  # 411 MB,   5.8 s
  grid_table:             {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 306 MB,   4.6 s
  grid_table_sim:         {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 306 MB,   5.0 s
  identify_robot:         {mem_mb: 1000, runtime: 10, cpus_per_task: 1}  # 467 MB,  50.1 s
  import_datarecord:      {mem_mb:  600, runtime: 10, cpus_per_task: 1}  # 295 MB,   4.2 s
  import_sequences:       {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 319 MB,   3.3 s
  ingest_campaign:        {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 352 MB,   5.3 s
  ingest_closed_loop:     {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 345 MB,   6.3 s
  ingest_datarecord:      {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 327 MB,   4.1 s
  ingest_subjects:        {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 347 MB,   4.8 s
  record_closed_loop:     {mem_mb: 1100, runtime: 10, cpus_per_task: 1}  # 522 MB,  17.9 s
  record_fixed:           {mem_mb: 1100, runtime: 10, cpus_per_task: 1}  # 516 MB,  12.6 s
  record_datarecord:      {mem_mb:  900, runtime: 10, cpus_per_task: 1}  # 450 MB,   8.3 s
  replay_closed_loop:     {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 394 MB,   7.6 s
  replay_fixed:           {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 373 MB,   6.9 s
  replay_datarecord:      {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 384 MB,   3.2 s
  replay_agreement_table: {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 369 MB,   4.3 s
  segment_sim:            {mem_mb:  900, runtime: 10, cpus_per_task: 1}  # 429 MB,   3.0 s
  segment_sim_length:     {mem_mb:  900, runtime: 10, cpus_per_task: 1}  # 431 MB,   4.0 s
  segment_subject:        {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 366 MB,   2.0 s
  select_models:          {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 306 MB,   2.9 s
  select_variants:        {mem_mb: 1000, runtime: 20, cpus_per_task: 1}  # 455 MB, 118.2 s
  simulate_campaign:      {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 340 MB,  38.5 s
  simulate_closed_loop:   {mem_mb:  900, runtime: 10, cpus_per_task: 1}  # 410 MB,  43.9 s
  simulate_subjects:      {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 331 MB,  43.0 s
  train_grid_fourhmms:    {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 377 MB,   9.7 s
  train_grid_onlyimp:     {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 381 MB,  10.6 s
  train_grid_rottra:      {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 377 MB,  13.7 s
  train_variant:          {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 356 MB,   6.0 s
  validate_sim:           {mem_mb: 1000, runtime: 10, cpus_per_task: 1}  # 453 MB,  58.3 s
  write_report:           {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 387 MB,   3.3 s
