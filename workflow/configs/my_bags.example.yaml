# Your own robot's bags: copy this file (e.g. to my_bags.yaml), put each trial under raw/mybags/
# (a .mcap file, or a rosbag2 folder: metadata.yaml and one MCAP storage file; a trial's id is the
# file's name without .mcap, or the bag folder's name), edit the values below, then
#   snakemake processed/mybags/sequences.parquet --cores all --configfile my_bags.yaml
# (targets before --configfile, which takes every word after it as another config file). Merged over
# workflow/config.yaml; every key is checked when Snakemake starts (a dry run too).
datasets:
  mybags:                       # the dataset's name: raw/mybags/, processed/mybags/, tables *_mybags
    kind: mcap                  # recorded trials (the default kind; the others are simulated and kuka2016)
    topics:                     # your topic names per role; other topics are ignored
      wrench: /ft_sensor/wrench   # geometry_msgs/msg/WrenchStamped at the grip, flange frame (required)
      pose: /iiwa/ee_pose         # geometry_msgs/msg/PoseStamped flange pose (required)
      mode: /experiment/mode      # std_msgs/msg/String robot mode: impedance, rotation or translation
      # intent: /protocol/intent  # std_msgs/msg/String intent; or label the trials with annotations below
      # joints: /joint_states     # sensor_msgs/msg/JointState, only for calibration.ty_correction
    frame: x_person_z_up        # where the flange frame's x and z point: x_person_z_up (x towards the
                                # person, z up), x_person_z_down, or x_base_z_down
    calibration:
      offsets: {fx: 0.0, fy: 0.0, fz: 0.0, tx: 0.0, ty: 0.0, tz: 0.0}  # N, N·m added to the raw wrench
      ty_correction: none       # none, running2hmms or running4hmms (the 2016 programs' J7 correction of Ty)
      # joint7_name: J7         # joint 7's name in the JointState messages (for ty_correction)
    time_base: header_stamp     # time the stamped messages by header.stamp (the sensor's clock), or
                                # log_time (the logger's, the default); String topics keep log_time
    max_gap_ms: 200             # a longer gap between wrench samples is refused (ms)
    # max_force_n: 500          # plausible limits of a sample: |F| (N), |T| (N·m), pose distance (m)
    # max_torque_nm: 100
    # max_position_m: 10
    trial_metadata:             # what every trial shares (bags have no 'trial' record); contract keys:
      task: TRANSLATION         #   task: ROTATION, TRANSLATION, COMBINED or free
      subject: p01              #   subject, hand, direction, speed, condition, ... (text; quote numbers)
    trial_table: trials.csv     # per trial (a 'trial' column, then contract keys such as condition), from
                                # the project root; its values override trial_metadata's
    annotations: annotations.csv  # labels: rows trial,start_s,end_s,intent (seconds from the trial's first
                                # tick; rest, rotation or translation; no overlaps), from the project root
    exclude: []                 # trial ids left out, never read (e.g. a recording cut short: [session_3])
    # test_trials: [session_1, session_4]  # the test split chosen by hand (the others train); default: a
                                # seeded split, round(n/3) of each stratum's n trials (README, "How many trials")
    study:                      # optional: the thesis' grids and replays on this dataset (its test split)
      grids: [8, 12]            # Table 8 (2HMMs_RotTra) and/or Table 12 (4HMMs) trained on its train split
      own_methods: [2HMMs_RotTra, 4HMMs, SwitchFunc]   # replayed with models trained on this dataset
      sim_methods: [2HMMs_RotTra, SwitchFunc]          # replayed with the simulation's models (sim-to-real)
