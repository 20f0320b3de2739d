"""Names of the study that the workflow needs before anything runs (no numpy, polars or scipy).

Snakemake reads these when it builds the DAG, so importing this module must stay cheap.
"""

from __future__ import annotations

# The recognizers' rate (thesis section 3.3): one tick every 40 ms, 25 Hz; every stage uses it.
TICK_MS = 40
TICK_S = TICK_MS / 1000
TICK_NS = TICK_MS * 1_000_000
TICK_HZ = 1000 / TICK_MS

# The thesis' four methods (Table 3), then the fifth: the 2-HMM variant chosen by grouped
# cross-validation on the real kuka2016 windows (issue 17; it runs when those data are present).
THESIS_METHODS = ("2HMMs_OnlyImp", "2HMMs_RotTra", "4HMMs", "SwitchFunc")
CV_METHOD = "2HMMs_CV"
METHOD_ORDER = (*THESIS_METHODS, CV_METHOD)
# One colour per method in every figure and the report (Okabe–Ito palette: distinguishable with colour-blindness).
METHOD_COLOURS = {"2HMMs_OnlyImp": "#E69F00", "2HMMs_RotTra": "#0072B2", "4HMMs": "#009E73", "SwitchFunc": "#CC79A7",
                  CV_METHOD: "#D55E00"}
# What each method is, in the report's words.
METHOD_ABOUT = {
    "2HMMs_OnlyImp": "two HMMs trained on data recorded in impedance mode",
    "2HMMs_RotTra": "two HMMs trained on rotation- and translation-mode data pooled",
    "4HMMs": "a pair of HMMs per robot mode, switching only when the other pair agrees",
    "SwitchFunc": "force-magnitude switching function with hysteresis (Karayiannidis et al. 2014)",
    CV_METHOD: "beyond the thesis: two HMMs whose features, covariance, states, window and decision rule were chosen "
               "by grouped cross-validation on the real kuka2016 train split (table_variants_kuka2016), retrained on "
               "each dataset's rotation- and translation-mode windows; runs only when the kuka2016 data are present",
}
# The decision column of a recording made elsewhere (kuka2016) that a method's replay is compared with.
RECORDED_COLUMN = {"SwitchFunc": "predicted_switchfunc", "2HMMs_OnlyImp": "predicted_hmm2", "2HMMs_RotTra": "predicted_hmm2",
                   "4HMMs": "predicted_hmm2", CV_METHOD: "predicted_hmm2"}
TASKS = ("ROTATION", "TRANSLATION", "COMBINED")
# (method, task) → thesis table number of the per-trial tables (Tables 5–7, 9–11, 13–18)
PER_TRIAL_TABLES = {
    ("2HMMs_OnlyImp", "ROTATION"): 5, ("2HMMs_OnlyImp", "TRANSLATION"): 6, ("2HMMs_OnlyImp", "COMBINED"): 7,
    ("2HMMs_RotTra", "ROTATION"): 9, ("2HMMs_RotTra", "TRANSLATION"): 10, ("2HMMs_RotTra", "COMBINED"): 11,
    ("4HMMs", "ROTATION"): 13, ("4HMMs", "TRANSLATION"): 14, ("4HMMs", "COMBINED"): 15,
    ("SwitchFunc", "ROTATION"): 16, ("SwitchFunc", "TRANSLATION"): 17, ("SwitchFunc", "COMBINED"): 18,
}
