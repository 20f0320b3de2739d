"""Studies built on the stages: cross-subject, recognizer variants, the simulation's realism (robot identification, calibration, lift fit, validation) and the study at several seeds."""
