"""Names of the study that the workflow needs before anything runs (no numpy, polars or scipy).

Snakemake reads these when it builds the DAG, so importing this module must stay cheap.
"""

from __future__ import annotations

# The thesis' four methods (Table 3), then the fifth: the 2-HMM variant chosen by grouped
# cross-validation on the real kuka2016 windows (issue 17; it runs when those data are present).
THESIS_METHODS = ("2HMMs_OnlyImp", "2HMMs_RotTra", "4HMMs", "SwitchFunc")
CV_METHOD = "2HMMs_CV"
METHOD_ORDER = (*THESIS_METHODS, CV_METHOD)
TASKS = ("ROTATION", "TRANSLATION", "COMBINED")
# (method, task) → thesis table number of the per-trial tables (Tables 5–7, 9–11, 13–18)
PER_TRIAL_TABLES = {
    ("2HMMs_OnlyImp", "ROTATION"): 5, ("2HMMs_OnlyImp", "TRANSLATION"): 6, ("2HMMs_OnlyImp", "COMBINED"): 7,
    ("2HMMs_RotTra", "ROTATION"): 9, ("2HMMs_RotTra", "TRANSLATION"): 10, ("2HMMs_RotTra", "COMBINED"): 11,
    ("4HMMs", "ROTATION"): 13, ("4HMMs", "TRANSLATION"): 14, ("4HMMs", "COMBINED"): 15,
    ("SwitchFunc", "ROTATION"): 16, ("SwitchFunc", "TRANSLATION"): 17, ("SwitchFunc", "COMBINED"): 18,
}
