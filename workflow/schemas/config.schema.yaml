$schema: "https://json-schema.org/draft/2020-12/schema"
description: Configuration of the co-manipulation intent workflow (workflow/config.yaml).
type: object
required: [seed, segment, hmm, recognizers, metrics, crosssubject, sim, datasets]
additionalProperties: false
$defs:
  frame:
    enum: [x_person_z_up, x_person_z_down, x_base_z_down]
    description: Flange frame of the recording (where its x and z axes point); turned into the contract's x towards the person, z up.
  states:
    type: array
    minItems: 1
    uniqueItems: true
    items: {type: integer, minimum: 1}
    description: Numbers of hidden states to try.
  topics:
    type: object
    description: Role → topic name, for bags recorded with other topic names.
    additionalProperties: false
    properties:
      wrench: {type: string, pattern: "^/", description: "geometry_msgs/msg/WrenchStamped at the grip R, flange frame"}
      pose: {type: string, pattern: "^/", description: "geometry_msgs/msg/PoseStamped flange pose"}
      mode: {type: string, pattern: "^/", description: "std_msgs/msg/String admittance mode"}
      intent: {type: string, pattern: "^/", description: "std_msgs/msg/String intent from the protocol"}
      predicted: {type: string, pattern: "^/", description: "std_msgs/msg/String prefix of online decisions"}
      human_wrench: {type: string, pattern: "^/", description: "simulation only: the person's wrench at H"}
      object_pose: {type: string, pattern: "^/", description: "simulation only: the board pose"}
      joints: {type: string, pattern: "^/", description: "sensor_msgs/msg/JointState (J7 for the Ty calibration)"}
  calibration:
    type: object
    description: Offsets added to the raw wrench, and the 2016 programs' Ty correction.
    additionalProperties: false
    properties:
      offsets:
        type: object
        description: N or N·m added per axis.
        additionalProperties: false
        properties:
          fx: {type: number}
          fy: {type: number}
          fz: {type: number}
          tx: {type: number}
          ty: {type: number}
          tz: {type: number}
      ty_correction: {enum: [none, running2hmms, running4hmms], description: "piecewise J7 correction of Ty"}
      joint7_name: {type: string, description: "name of joint 7 in the JointState messages"}
  sequence_files:
    type: object
    required: [rotation, translation]
    additionalProperties: false
    properties:
      rotation: {type: string, description: "Jahmm file of rotation sequences"}
      translation: {type: string, description: "Jahmm file of translation sequences"}
  simulated_dataset:
    type: object
    description: The simulated default dataset.
    additionalProperties: false
    required: [kind, training_campaigns, calibration]
    properties:
      kind: {const: simulated, description: "simulated by the workflow itself (raw/<name>/<campaign>/); exactly one"}
      training_campaigns:
        type: array
        minItems: 1
        items: {enum: [train_impedance, train_rotation, train_translation]}
        description: Campaigns whose trials are segmented into the training/test sequences.
      max_gap_ms: {type: number, exclusiveMinimum: 0}
      max_force_n: {type: number, exclusiveMinimum: 0, description: "largest plausible |F| of a recorded wrench sample (N); default 500"}
      max_torque_nm: {type: number, exclusiveMinimum: 0, description: "largest plausible |T| of a recorded wrench sample (N·m); default 100"}
      max_position_m: {type: number, exclusiveMinimum: 0, description: "largest plausible distance of a recorded pose from its frame origin (m); default 10"}
      frame: {$ref: "#/$defs/frame"}
      topics: {$ref: "#/$defs/topics"}
      calibration: {$ref: "#/$defs/calibration"}
  kuka2016_dataset:
    type: object
    description: The 2016 KUKA recordings; skipped when `path` is absent.
    additionalProperties: false
    required: [kind, path, datarecord, sequences, calibration, max_gap_ms]
    properties:
      kind: {const: kuka2016, description: "the thesis robot's text files (DataRecord log, Jahmm sequences) through their importers"}
      path: {type: string, description: "folder of the recordings, relative to the project root"}
      datarecord: {type: string, description: "DataRecord.txt-format log inside `path`"}
      sequences: {$ref: "#/$defs/sequence_files"}
      test_sequences:
        description: Held-out Jahmm test files (paths relative to the project root), or null for a seeded 2:1 split.
        oneOf: [{type: "null"}, {$ref: "#/$defs/sequence_files"}]
      max_gap_ms: {type: number, exclusiveMinimum: 0, description: "longest allowed gap between wrench samples"}
      max_force_n: {type: number, exclusiveMinimum: 0, description: "largest plausible |F| of a recorded wrench sample (N); default 500"}
      max_torque_nm: {type: number, exclusiveMinimum: 0, description: "largest plausible |T| of a recorded wrench sample (N·m); default 100"}
      max_position_m: {type: number, exclusiveMinimum: 0, description: "largest plausible distance of a recorded pose from its frame origin (m); default 10"}
      frame: {$ref: "#/$defs/frame"}
      topics: {$ref: "#/$defs/topics"}
      calibration: {$ref: "#/$defs/calibration"}
  mcap_dataset:
    type: object
    description: A recorded dataset of MCAP trials dropped in raw/<name>/.
    additionalProperties: false
    properties:
      kind: {const: mcap, description: "recorded MCAP trials or rosbag2 folders in raw/<name>/ (the default kind)"}
      trial_metadata:
        type: object
        additionalProperties: {type: string}
        description: "metadata (contract keys: task, condition, subject, ...) of files that have no 'trial' Metadata record, as real ROS 2 bags; the trial id is the file's name"
      annotations: {type: string, description: "CSV of intent intervals (trial, start_s, end_s, intent; seconds from the trial's first tick), relative to the project root"}
      trial_table: {type: string, description: "CSV of metadata per trial (a trial column, then contract keys) for files without a 'trial' record, relative to the project root"}
      exclude:
        type: array
        items: {type: string}
        description: "trial ids (an MCAP file's or a rosbag2 folder's name) left out of the dataset, e.g. a damaged recording; never read"
      test_trials:
        type: array
        minItems: 1
        items: {type: string}
        description: "the test split chosen by hand: these trial ids test, every other trial trains (instead of the seeded stratified 2:1 split per condition and intents)"
      time_base:
        enum: [log_time, header_stamp]
        description: "time of a stamped message (wrench, pose, joint states): its MCAP log_time (default) or its header.stamp (the sensor's clock); String topics have no header and keep log_time"
      max_gap_ms: {type: number, exclusiveMinimum: 0}
      max_force_n: {type: number, exclusiveMinimum: 0, description: "largest plausible |F| of a recorded wrench sample (N); default 500"}
      max_torque_nm: {type: number, exclusiveMinimum: 0, description: "largest plausible |T| of a recorded wrench sample (N·m); default 100"}
      max_position_m: {type: number, exclusiveMinimum: 0, description: "largest plausible distance of a recorded pose from its frame origin (m); default 10"}
      frame: {$ref: "#/$defs/frame"}
      topics: {$ref: "#/$defs/topics"}
      calibration: {$ref: "#/$defs/calibration"}
      study: {$ref: "#/$defs/study"}
  study:
    type: object
    additionalProperties: false
    description: "the study on a labelled recorded dataset (its windows need both intents): thesis grids on its windows, and every listed method replayed over its frames against its labels → table_replay_*_<source>_<dataset>"
    properties:
      grids:
        type: array
        uniqueItems: true
        items: {enum: [8, 12]}
        description: "Table 8 (2HMMs_RotTra: the rotation- and translation-mode windows pooled) and/or Table 12 (4HMMs: a pair per robot mode) trained on this dataset; their selected models are its own"
      own_methods:
        type: array
        uniqueItems: true
        items: {type: string}
        description: "replayed with models trained on this dataset (pipeline.core.catalog.OWN_TRAINABLE: 2HMMs_RotTra, which needs grid 8, 4HMMs grid 12, SwitchFunc fitted on its labelled ticks)"
      sim_methods:
        type: array
        uniqueItems: true
        items: {type: string}
        description: "replayed with the simulation's models (sim-to-real): any method of pipeline.core.catalog.METHODS; 2HMMs_CV only when the kuka2016 data are present"
properties:
  seed:
    type: integer
    minimum: 0
    description: Seed of every random draw; combined with a stable hash of each trial id.
  segment:
    type: object
    description: Windowing of frames into labelled sequences.
    additionalProperties: false
    required: [window, features, stride, test_fraction]
    properties:
      window: {type: integer, minimum: 2, description: "L, ticks per sequence"}
      features:
        type: array
        minItems: 1
        uniqueItems: true
        items: {enum: [fx, fy, fz, tx, ty, tz, x, y, yaw]}
        description: Feature columns of each observation, in order.
      stride: {type: integer, minimum: 1, description: "ticks between window starts"}
      test_fraction: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, description: "share of trials in the test split (kuka2016: of lines, split over groups of overlapping lines)"}
  hmm:
    type: object
    description: HMM training and model selection.
    additionalProperties: false
    required: [n_iter, tol, n_restarts, covariance_floor, kmeans_iter, backend, selection_rule, grids]
    properties:
      n_iter: {type: integer, minimum: 1, description: "Baum-Welch iteration cap"}
      tol: {type: number, exclusiveMinimum: 0, description: "convergence threshold on the training LL gain (nats)"}
      n_restarts: {type: integer, minimum: 1, description: "seeded initialisations; best training LL kept"}
      covariance_floor: {type: number, exclusiveMinimum: 0, description: "smallest covariance eigenvalue"}
      kmeans_iter: {type: integer, minimum: 1, description: "Lloyd iterations of the k-means initialisation"}
      backend: {enum: [batched, hmmlearn], description: "who runs Baum-Welch: the batched E/M-steps (pipeline/models/baum_welch.py) or hmmlearn's fit"}
      selection_rule: {enum: [best_accuracy_fewest_states, same_states_best_mean_accuracy], description: "how a grid picks its model; both rules rank cells by balanced accuracy (mean per-intent recall), each cell trained and tested on windows balanced per intent, drawn from the seed"}
      grids:
        type: object
        description: The selection grids of Tables 4, 8 and 12.
        additionalProperties: false
        required: [onlyimp, rottra, fourhmms]
        properties:
          onlyimp:
            type: object
            additionalProperties: false
            required: [states, lengths]
            properties:
              states: {$ref: "#/$defs/states"}
              lengths: {type: array, minItems: 1, uniqueItems: true, items: {type: integer, minimum: 2}, description: "window lengths L"}
          rottra:
            type: object
            additionalProperties: false
            required: [states]
            properties:
              states: {$ref: "#/$defs/states"}
          fourhmms:
            type: object
            additionalProperties: false
            required: [states]
            properties:
              states: {$ref: "#/$defs/states"}
  recognizers:
    type: object
    description: How the recognizers start.
    additionalProperties: false
    required: [initial, warmup]
    properties:
      initial: {enum: [rotation, translation], description: "decision before the first vote"}
      warmup: {enum: [zeros, wait], description: "zeros: zero-filled window as in 2016; wait: hold the initial decision for L ticks"}
      switchfunc:
        type: object
        description: How SwitchFunc's threshold f0 and hysteresis delta are fitted (thesis eqs. 24-26).
        additionalProperties: false
        required: [campaigns]
        properties:
          campaigns:
            type: array
            minItems: 1
            uniqueItems: true
            items: {enum: [train_impedance, train_rotation, train_translation]}
            description: Simulated training campaigns whose labelled (non-rest) ticks give mu and sigma of F = sqrt(fx^2 + fy^2); f0 = mu - sigma/2, delta = sigma.
  metrics:
    type: object
    description: Metrics and statistics.
    additionalProperties: false
    required: [hold_s, alpha]
    properties:
      hold_s: {type: number, exclusiveMinimum: 0, description: "detection latency: how long a matching decision must hold (s)"}
      alpha: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, description: "significance level"}
  crosssubject:
    type: object
    description: Cross-subject evaluation (pipeline/studies/crosssubject.py), a simulated campaign of its own; leave-one-subject-out against within-subject training.
    additionalProperties: false
    required: [subjects, trials_per_intent, attempts_per_trial]
    properties:
      subjects: {type: integer, minimum: 2, maximum: 99, description: "simulated subjects s01 ... sNN, each drawn from sim.person's ranges by the seed and its id"}
      trials_per_intent: {type: integer, minimum: 2, description: "per subject and robot mode (impedance, rotation, translation): training trials of each intent; 2 or more, so the per-subject split has a train and a test trial"}
      attempts_per_trial: {type: integer, minimum: 1, description: "movements per trial, alternating directions"}
  sim:
    type: object
    description: Overrides of the simulator's defaults (pipeline/sim/config.py); unknown keys are refused at start.
  datasets:
    type: object
    description: "Datasets by name; each section's `kind` says what it is: simulated (exactly one), mcap (the default) or kuka2016."
    minProperties: 1
    additionalProperties:
      type: object
      if: {required: [kind], properties: {kind: {const: simulated}}}
      then: {$ref: "#/$defs/simulated_dataset"}
      else:
        if: {required: [kind], properties: {kind: {const: kuka2016}}}
        then: {$ref: "#/$defs/kuka2016_dataset"}
        else: {$ref: "#/$defs/mcap_dataset"}
