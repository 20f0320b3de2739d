# The large study at a tenth of its size (to measure the cost per trial from 100 to 1,000 trials).
#   snakemake --cores all --configfile workflow/configs/medium.yaml
# Simulated trials: training 3 × 10, closed loop 3 × 4 × 5, fixed mode 2 × 4: 98.
sim:
  protocol:
    subjects: [s01, s02, s03, s04, s05, s06, s07, s08, s09, s10]
    eval_trials: 4
    fixed_trials: 4
    train_trials_per_intent: 5
crosssubject:
  subjects: 10
  trials_per_intent: 2
  attempts_per_trial: 4
