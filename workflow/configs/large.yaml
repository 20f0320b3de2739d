# A 1,000-trial study: ten simulated subjects (their parameters drawn from the person
# model's ranges, pipeline/sim/config.py PersonConfig) and every campaign scaled up.
#   snakemake --cores all --configfile workflow/configs/large.yaml
# Run it in its own clone: it writes the same raw/, processed/ and reports/ as the default.
# Simulated trials: training 3 × 108, closed loop 3 tasks × 40 × 5 methods (4 without the
# kuka2016 data), fixed mode 2 × 40: 1,004 (884 without kuka2016), plus the cross-subject
# campaign: 10 subjects × 3 modes × 2 intents × 6 trials = 360.
sim:
  protocol:
    subjects: [s01, s02, s03, s04, s05, s06, s07, s08, s09, s10]
    eval_trials: 40
    fixed_trials: 40
    train_trials_per_intent: 54
crosssubject:       # the cross-subject campaign at ten people, twice the trials each
  subjects: 10
  trials_per_intent: 6
  attempts_per_trial: 4
