"""Names of the study that the workflow needs before anything runs (no numpy, polars or scipy).

Snakemake reads these when it builds the DAG, so importing this module must stay cheap.
"""

from __future__ import annotations

from dataclasses import dataclass

# The recognizers' rate (thesis section 3.3): one tick every 40 ms, 25 Hz; every stage uses it.
TICK_MS = 40
TICK_S = TICK_MS / 1000
TICK_NS = TICK_MS * 1_000_000
TICK_HZ = 1000 / TICK_MS

# The recognition methods: one entry each, and everything the package and the workflow need to know
# of a method follows from it (its colour and words, the files its recognizer loads, how those files
# are made, how its recognizer is built). The thesis' four (Table 3), then the fifth: the 2-HMM
# variant chosen by grouped cross-validation on the real kuka2016 windows.


@dataclass(frozen=True)
class Method:
    """One recognition method.

    Attributes
    ----------
    name : str
        As the tables, files and config name it.
    colour : str
        Its colour in every figure and the report (Okabe–Ito palette: distinguishable with colour-blindness).
    about : str
        What it is, in the report's words.
    recorded_column : str
        The decision column of a recording made elsewhere (kuka2016) that its replay is compared with.
    trained_by : str
        How its model folder ``processed/<dataset>/models/<name>/`` is made: ``grid:<table>`` (selected
        from that thesis selection grid, :mod:`pipeline.models.selection`), ``switchfunc`` (f0, δ fitted on
        labelled ticks, ``params.json``), ``variant`` (:mod:`pipeline.studies.train_variant`, from the reference
        dataset's cross-validation).
    model_files : tuple of str
        The files of that folder its workflow jobs depend on (``()``: SwitchFunc's parameters are an
        input of their own).
    build : str
        The factory in :mod:`pipeline.recognize.recognizers` that builds its recognizer from that folder.
    models_from : str, optional
        Another method whose model folder it reads (a new decision rule on models already trained);
        its own folder otherwise.
    needs_reference : bool
        Runs only when a reference kuka2016 dataset is present (it is chosen on its windows).
    thesis : bool
        One of the thesis' own methods (its tables have a thesis counterpart).
    """

    name: str
    colour: str
    about: str
    recorded_column: str
    trained_by: str
    model_files: tuple[str, ...]
    build: str
    models_from: str | None = None
    needs_reference: bool = False
    thesis: bool = True

    @property
    def folder(self) -> str | None:
        """Its folder under a dataset's ``models/``; None when it loads no files (SwitchFunc)."""
        return (self.models_from or self.name) if self.model_files else None

    @property
    def grid(self) -> int | None:
        """The thesis selection grid (Table 4, 8 or 12) its models are selected from, if any."""
        return int(self.trained_by.split(":")[1]) if self.trained_by.startswith("grid:") else None


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method(
            "2HMMs_OnlyImp",
            "#E69F00",
            "two HMMs trained on data recorded in impedance mode",
            "predicted_hmm2",
            "grid:4",
            ("selection.json",),
            "two_hmms",
        ),
        Method(
            "2HMMs_RotTra",
            "#0072B2",
            "two HMMs trained on rotation- and translation-mode data pooled",
            "predicted_hmm2",
            "grid:8",
            ("selection.json",),
            "two_hmms",
        ),
        Method(
            "4HMMs",
            "#009E73",
            "a pair of HMMs per robot mode, switching only when the other pair agrees",
            "predicted_hmm2",
            "grid:12",
            ("selection.json",),
            "four_hmms",
        ),
        Method(
            "SwitchFunc",
            "#CC79A7",
            "force-magnitude switching function with hysteresis (Karayiannidis et al. 2014)",
            "predicted_switchfunc",
            "switchfunc",
            (),
            "switch_func",
        ),
        Method(
            "2HMMs_CV",
            "#D55E00",
            "beyond the thesis: two HMMs whose features, covariance, states, window and decision rule were chosen "
            "by grouped cross-validation on the real kuka2016 train split (table_variants_kuka2016), retrained on "
            "each dataset's rotation- and translation-mode windows; runs only when the kuka2016 data are present",
            "predicted_hmm2",
            "variant",
            ("rotation.json", "translation.json", "rule.json", "selection.json"),
            "two_hmms_with_rule",
            needs_reference=True,
            thesis=False,
        ),
    )
}
THESIS_METHODS = tuple(name for name, m in METHODS.items() if m.thesis)
CV_METHOD = "2HMMs_CV"
METHOD_ORDER = tuple(METHODS)
METHOD_COLOURS = {name: m.colour for name, m in METHODS.items()}
METHOD_ABOUT = {name: m.about for name, m in METHODS.items()}
RECORDED_COLUMN = {name: m.recorded_column for name, m in METHODS.items()}
# Thesis selection grid → the method selected from it (Tables 4, 8, 12).
GRID_METHODS = {m.grid: name for name, m in METHODS.items() if m.grid is not None and m.models_from is None}
# The thesis' HMM methods, each an intent pair (or two) selected from its own grid, in catalog order:
# 2HMMs_OnlyImp, 2HMMs_RotTra, 4HMMs (thesis Table 3). 2HMMs_CV has HMMs too but no grid.
HMM_METHODS: tuple[str, ...] = tuple(name for name, m in METHODS.items() if m.grid is not None and m.models_from is None)
# What a recorded dataset's study can train on its own windows (datasets.<name>.study.own_methods):
# the methods selected from grids 8 and 12 (rotation-/translation-mode windows) and SwitchFunc.
OWN_TRAINABLE = tuple(name for name, m in METHODS.items() if m.grid in (8, 12) or m.trained_by == "switchfunc")


def methods_to_run(reference_present: bool) -> list[str]:
    """The methods a run evaluates: every method, those chosen on a reference dataset only with one."""
    return [name for name, m in METHODS.items() if reference_present or not m.needs_reference]


# The thesis' model-selection grids (sections 4.1–4.3): each selects one method's models; its columns
# are window lengths (Table 4), the configured window alone (Table 8) or the robot modes (Table 12), its
# numbers of states come from config hmm.grids.<config_key>, and Table 12 selects per column.
@dataclass(frozen=True)
class Grid:
    number: int
    slug: str  # table_<number>_<slug>[_<dataset>]
    method: str
    config_key: str
    columns: str  # "lengths" | "window" | "modes"
    per_column: bool = False


GRIDS: dict[int, Grid] = {
    g.number: g
    for g in (
        Grid(4, "onlyimp_states_lengths", "2HMMs_OnlyImp", "onlyimp", "lengths"),
        Grid(8, "rottra_states", "2HMMs_RotTra", "rottra", "window"),
        Grid(12, "4hmms_states", "4HMMs", "fourhmms", "modes", per_column=True),
    )
}
GRID_OF_METHOD = {g.method: g for g in GRIDS.values()}
assert GRID_METHODS == {n: g.method for n, g in GRIDS.items()}, "a grid method must say its grid (Method.trained_by)"

# The figures of the thesis' chapter 4 the study draws (Figs. 29–35) and the latency distributions,
# by what they show; then a heatmap per selection grid (``figure_selection_<slug>[_<dataset>]``).
FIGURE_STEMS: dict[str, str] = {
    "TRANSLATION": "figure_29_translation_4hmms",
    "ROTATION": "figure_30_rotation_4hmms",
    "COMBINED": "figure_31_combined_4hmms",
    "fast_slow": "figure_32_fast_rotation_slow_translation",
    "switches": "figure_33_switches",
    "accuracy": "figure_34_accuracy",
    "fast_slow_accuracy": "figure_35_fast_slow_accuracy",
    "latencies": "figure_latency_distributions",
}


def selection_figure_stem(slug: str, dataset: str | None = None) -> str:
    """``figure_selection_<slug>[_<dataset>]``: the heatmap of a selection-grid table."""
    return f"figure_selection_{slug}" + (f"_{dataset}" if dataset else "")


# Every figure of the simulated study, in the report's order.
STUDY_FIGURES: tuple[str, ...] = (
    *(stem for key, stem in FIGURE_STEMS.items() if key != "latencies"),
    *(selection_figure_stem(g.slug) for g in GRIDS.values()),
    FIGURE_STEMS["latencies"],
)


# The protocol's campaigns (thesis section 3.4): name → Campaign. Training campaigns hold the robot in
# one mode; closed-loop ones let the recognizer decide; fixed-mode ones hold it at a set speed (Table 24).
@dataclass(frozen=True)
class Campaign:
    name: str
    kind: str  # "train" | "eval"
    task: str
    mode: str | None  # the robot mode held; None: the recognizer decides (closed loop)
    speed: str


CAMPAIGNS: dict[str, Campaign] = {
    c.name: c
    for c in (
        Campaign("train_impedance", "train", "TRAINING", "impedance", "self_selected"),
        Campaign("train_rotation", "train", "TRAINING", "rotation", "self_selected"),
        Campaign("train_translation", "train", "TRAINING", "translation", "self_selected"),
        Campaign("eval_rotation", "eval", "ROTATION", None, "self_selected"),
        Campaign("eval_translation", "eval", "TRANSLATION", None, "self_selected"),
        Campaign("eval_combined", "eval", "COMBINED", None, "self_selected"),
        Campaign("fast_rotation", "eval", "ROTATION", "rotation", "fast"),
        Campaign("slow_translation", "eval", "TRANSLATION", "translation", "slow"),
    )
}
TRAINING_CAMPAIGNS = tuple(n for n, c in CAMPAIGNS.items() if c.kind == "train")
CLOSED_LOOP_CAMPAIGNS = tuple(n for n, c in CAMPAIGNS.items() if c.kind == "eval" and c.mode is None)
FIXED_CAMPAIGNS = tuple(n for n, c in CAMPAIGNS.items() if c.kind == "eval" and c.mode is not None)
# The thesis fitted SwitchFunc on its rotation- and translation-mode recordings (section 4.4).
SWITCHFUNC_CAMPAIGNS = ("train_rotation", "train_translation")

TASKS = ("ROTATION", "TRANSLATION", "COMBINED")
# (method, task) → thesis table number of the per-trial tables (Tables 5–7, 9–11, 13–18)
PER_TRIAL_TABLES = {
    ("2HMMs_OnlyImp", "ROTATION"): 5,
    ("2HMMs_OnlyImp", "TRANSLATION"): 6,
    ("2HMMs_OnlyImp", "COMBINED"): 7,
    ("2HMMs_RotTra", "ROTATION"): 9,
    ("2HMMs_RotTra", "TRANSLATION"): 10,
    ("2HMMs_RotTra", "COMBINED"): 11,
    ("4HMMs", "ROTATION"): 13,
    ("4HMMs", "TRANSLATION"): 14,
    ("4HMMs", "COMBINED"): 15,
    ("SwitchFunc", "ROTATION"): 16,
    ("SwitchFunc", "TRANSLATION"): 17,
    ("SwitchFunc", "COMBINED"): 18,
}
