# Default configuration of the workflow. Every key is described in schemas/config.schema.yaml,
# which Snakemake validates at start: a bad value stops the run with a message naming the key.
# Override any key with `snakemake --config key=value` or a second `--configfile`.

# Seed of every random draw (splits, simulated subjects and trials, HMM restarts).
# Each draw also depends on a stable hash of the trial id, never on Python's salted hash().
seed: 2016

# Windowing of the 25 Hz frames into labelled sequences (thesis section 3.3).
segment:
  window: 25                 # L, ticks per sequence (25 ticks = 1 s)
  features: [ty, tz, fx]     # the thesis' observation vector, eq. 20 (N·m, N·m, N)
  stride: 25                 # ticks between window starts; 25 = non-overlapping windows
  test_fraction: 0.3333333333333333   # share of trials (per stratum) in the test split (thesis: 1/3); kuka2016: of lines, drawn over groups of overlapping lines

# HMM training and model selection (thesis sections 3.3, 4.1-4.3).
hmm:
  n_iter: 100                # Baum-Welch iteration cap
  tol: 0.01                  # convergence: gain in training log-likelihood per iteration (nats)
  n_restarts: 3              # seeded k-means initialisations; the best training LL is kept
  covariance_floor: 1.0e-4   # smallest covariance eigenvalue (feature units squared); logged when it acts
  kmeans_iter: 50            # Lloyd iterations of the k-means initialisation
  backend: batched           # Baum-Welch: batched (all windows at once, equal to hmmlearn to rounding) or hmmlearn
  selection_rule: best_accuracy_fewest_states   # the thesis' rule; or same_states_best_mean_accuracy. Both rank by balanced accuracy on windows balanced per intent (seeded)
  grids:
    onlyimp: {states: [2, 3, 4, 5], lengths: [10, 15, 20, 25, 30, 35]}   # Table 4
    rottra: {states: [2, 3, 4, 5, 6, 7]}                                # Table 8 (length = segment.window)
    fourhmms: {states: [2, 3, 4, 5]}                                    # Table 12

# The four recognizers (thesis Table 3) as they run in the loop and offline.
recognizers:
  initial: rotation          # decision before the first vote; the 2016 robot started in rotation (thesis 4.4)
  warmup: zeros              # zeros: the window starts zero-filled, as the 2016 program did; wait: hold `initial` until L ticks
  switchfunc:
    # Training campaigns whose labelled (non-rest) ticks give mu and sigma of F = sqrt(fx^2 + fy^2),
    # hence f0 = mu - sigma/2 and delta = sigma (thesis eqs. 24-26). The thesis fitted on its
    # recorded interaction data, the rotation- and translation-mode windows; add train_impedance
    # to fit on all three campaigns (in the default run f0 + delta rises from ~14 N to ~19 N; thesis: 11.8 N).
    # Any of train_impedance, train_rotation, train_translation; at least one.
    campaigns: [train_rotation, train_translation]

# Metrics and statistics (thesis section 3.5).
metrics:
  hold_s: 0.2                # detection latency: the decision must hold this long (s)
  alpha: 0.05                # significance level of the Welch t-tests

# Cross-subject evaluation (pipeline/studies/crosssubject.py): a campaign of its own beside the
# default study's one subject (sim.protocol.subjects, as in the thesis). Subjects s01 ... sNN, each drawn
# from sim.person's ranges by the seed and the subject id (s01 is the default study's person), each with
# training trials in impedance, rotation and translation mode, split into train/test trials per subject
# by the segment stage; every method trained within subject and leave-one-subject-out, tested on the
# subject's test trials. Counts are modest so that the default run grows by well under a minute: with 3
# trials per intent each subject has 2 train and 1 test trial per mode and intent (2 is the least that
# gives both), 4 attempts give 24-48 test windows per subject; 8 subjects x 18 trials simulate in ~21 s
# of CPU (one job, ~0.15 s a trial) and the 16 folds train and score in ~20 s: ~55 s of CPU in all. More
# subjects or trials: less noisy per-subject accuracies, at about that cost per trial.
crosssubject:
  subjects: 8                # at least 2; ids s01 ... s08
  trials_per_intent: 3       # per subject and robot mode: trials of each intent (>= 2)
  attempts_per_trial: 4      # movements per trial, alternating directions (the default study's campaigns: 6)

# The simulated testbed (pipeline/sim/config.py holds every default; docs/calibration.md how each was chosen).
# Put overrides here, e.g. `sim: {servo: {lag_s: 0.1}, sensor: {kind: perfect}}`.
sim: {}

datasets:
  # The built-in default: simulated by the workflow itself (raw/sim/<campaign>/<trial>.mcap).
  sim:
    kind: simulated
    training_campaigns: [train_impedance, train_rotation, train_translation]
    max_gap_ms: 200
    calibration:                         # undoes the simulated sensor's offsets and Ty bias
      offsets: {fx: -3.6, fy: 3.0, fz: -14.5}
      ty_correction: running2hmms
      joint7_name: J7

  # Real recordings of the thesis robot. Skipped, with one message, when `path` is absent.
  kuka2016:
    kind: kuka2016                       # read by the text importers; the simulation's reference
    path: ../shared/data/kuka2016        # relative to the project root
    datarecord: DataRecord.txt           # continuous 5-min log → one MCAP trial
    sequences:                           # Jahmm files and the intent each one holds
      rotation: dataTrainRot.txt
      translation: dataTrainTra.txt
    # Held-out test split, if you have it: {rotation: <path>, translation: <path>} (Jahmm format).
    # Without it the training files are split 2:1 per intent, seeded.
    test_sequences: null
    max_gap_ms: 600                      # the 2016 logger dropped up to ~0.5 s now and then
    frame: x_base_z_down                 # the iiwa tool frame: z down (KUKA C ≈ π), x back towards the base
    calibration:                         # what the 2016 program applied online
      offsets: {fx: -3.6, fy: 3.0, fz: -14.5}
      ty_correction: running2hmms        # none | running2hmms | running4hmms (README of kuka2016)
      joint7_name: J7
