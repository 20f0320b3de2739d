# SLURM profile (issue 16): snakemake --workflow-profile workflow/profiles/slurm
# Needs the cluster extra: pip install -c constraints.txt -e ".[cluster]" (snakemake-executor-plugin-slurm).
# Tested by tests/cluster/test_slurm.py on a one-node SLURM (tests/cluster/start_slurm.sh): the small
# config's outputs through this profile are byte-identical to a local run's. README, "Running on a cluster".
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
# Per rule, from measured peaks (v0.6.3, the default config workflow/config.yaml with ../shared,
# 70 jobs; tests/cluster/measure_resources.py): a wrapper around every `pipeline` verb reads the
# verb's peak RSS from wait4 (ru_maxrss, exact) and its wall time, once in a local run and once
# inside SLURM jobs through this profile, where the job's own Snakemake (and its shell) add a constant
# ~187 MB (their VmHWM). mem_mb = 2 x (largest verb peak + that), rounded up to 100 MB; runtime
# (minutes) = 10 where every job took under 10 s, 20 where one took 10-33 s (a loaded 2-core machine,
# at least 36x the longest). Every verb is one process and single-threaded (BLAS limited to one
# thread where it trains; CPU time <= wall time in every job), so cpus_per_task is 1. The comment on
# each line: job peak measured inside SLURM, longest wall time. Rules the default run does not have
# (ingest_recorded, segment_recorded: your own MCAP datasets) take default-resources. A larger config
# (more trials per campaign) needs more: --set-resources <rule>:mem_mb=<MB>.
set-resources:
  calibration_table:     {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 391 MB,  5.4 s
  draw_figures:          {mem_mb: 1000, runtime: 20, cpus_per_task: 1}  # 453 MB, 12.7 s
  eval_tables:           {mem_mb: 1000, runtime: 10, cpus_per_task: 1}  # 460 MB,  2.3 s
  evaluate_closed_loop:  {mem_mb: 1100, runtime: 10, cpus_per_task: 1}  # 509 MB,  4.4 s
  evaluate_fixed:        {mem_mb:  900, runtime: 10, cpus_per_task: 1}  # 427 MB,  8.0 s
  fit_switchfunc:        {mem_mb:  900, runtime: 10, cpus_per_task: 1}  # 411 MB,  3.4 s
  grid_table:            {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 306 MB,  1.3 s
  grid_table_sim:        {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 306 MB,  1.6 s
  identify_robot:        {mem_mb: 1000, runtime: 20, cpus_per_task: 1}  # 470 MB, 24.3 s
  import_datarecord:     {mem_mb:  600, runtime: 10, cpus_per_task: 1}  # 294 MB,  3.7 s
  import_sequences:      {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 319 MB,  2.6 s
  ingest_campaign:       {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 353 MB,  3.0 s
  ingest_closed_loop:    {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 349 MB,  2.1 s
  ingest_kuka2016:       {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 327 MB,  1.6 s
  record_closed_loop:    {mem_mb: 1100, runtime: 10, cpus_per_task: 1}  # 521 MB,  6.1 s
  record_fixed:          {mem_mb: 1000, runtime: 10, cpus_per_task: 1}  # 490 MB,  4.8 s
  record_kuka2016:       {mem_mb:  900, runtime: 10, cpus_per_task: 1}  # 432 MB,  2.2 s
  replay_closed_loop:    {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 396 MB,  2.1 s
  replay_fixed:          {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 373 MB,  2.2 s
  replay_kuka2016:       {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 374 MB,  1.6 s
  replay_table_kuka2016: {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 364 MB,  1.6 s
  segment_sim:           {mem_mb:  900, runtime: 10, cpus_per_task: 1}  # 432 MB,  1.5 s
  segment_sim_length:    {mem_mb:  900, runtime: 10, cpus_per_task: 1}  # 436 MB,  1.6 s
  select_models:         {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 306 MB,  1.6 s
  select_models_sim:     {mem_mb:  700, runtime: 10, cpus_per_task: 1}  # 307 MB,  1.4 s
  select_variants:       {mem_mb:  900, runtime: 20, cpus_per_task: 1}  # 448 MB, 32.9 s
  simulate_campaign:     {mem_mb:  700, runtime: 20, cpus_per_task: 1}  # 339 MB, 18.2 s
  simulate_closed_loop:  {mem_mb:  800, runtime: 20, cpus_per_task: 1}  # 392 MB, 23.9 s
  train_grid_fourhmms:   {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 377 MB,  3.6 s
  train_grid_onlyimp:    {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 381 MB,  4.2 s
  train_grid_rottra:     {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 377 MB,  4.4 s
  validate_sim:          {mem_mb: 1000, runtime: 20, cpus_per_task: 1}  # 453 MB, 17.2 s
  write_report:          {mem_mb:  800, runtime: 10, cpus_per_task: 1}  # 386 MB,  1.8 s
