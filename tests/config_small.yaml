# A small complete config for the end-to-end tests (tests/test_workflow.py): every stage runs,
# on few trials and a small selection grid. Merged over workflow/config.yaml.
hmm:
  n_iter: 20
  n_restarts: 1
  grids:
    onlyimp: {states: [2], lengths: [20, 25]}
    rottra: {states: [2, 3]}
    fourhmms: {states: [2]}
sim:
  protocol:
    eval_trials: 2
    train_trials_per_intent: 3
    train_attempts_per_trial: 2
crosssubject:               # 3 subjects, each 1 train and 1 test trial per mode and intent
  subjects: 3
  trials_per_intent: 2
  attempts_per_trial: 2
