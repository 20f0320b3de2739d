"""What ``reports/report.html`` should show, and where: its sections and the tables and figures in them.

Every table and figure the page should hold is named up front by a :class:`ReportItem` in a
section of :data:`SECTIONS` (the order of the thesis' chapter 4): :data:`THESIS_ITEMS` is the list
of DESIGN.md, with the thesis' figure captions (chapters 4 and 5); :func:`real_items`,
:func:`recorded_items` and :func:`eval_table_items` add what a reference kuka2016 dataset, the
recorded datasets' studies and the evaluation's own tables bring; :func:`expected_items` is all of
them for a run's config. :mod:`pipeline.report.report` finds their files and writes the page.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

from pipeline.core.catalog import GRIDS, selection_figure_stem

SECTIONS: tuple[tuple[str, str], ...] = (
    ("findings", "What this run finds"),
    ("setup", "Setup and parameters"),
    ("selection", "Model selection"),
    ("methods", "Results per method"),
    ("summaries", "Summaries with significance"),
    ("fast_slow", "Fast rotation and slow translation"),
    ("real", "Real-data results (kuka2016)"),  # the kind of dataset: the thesis robot's files
    ("recorded", "Recorded datasets"),
    ("validation", "Is the simulation real enough?"),
    ("cross_subject", "Across simulated subjects (beyond the thesis)"),
    ("rerun", "Rerun recordings"),
    ("provenance", "What produced this report"),
)


@dataclass(frozen=True)
class ReportItem:
    """One table or figure the report should show.

    Attributes
    ----------
    kind : {"table", "figure"}
    name : str
        File stem under the tables or figures folder (no extension), or an ``fnmatch`` pattern
        such as ``"table_04_*"`` (:func:`pipeline.report.report.find_products` keeps a dataset's files, ending in
        ``_<dataset>``, to the items whose names end so: ``table_08_*`` is the simulated Table 8 only).
    label : str
        How the page names it ("Table 4", "Figure 29", "Welch's t-tests").
    section : str
        Key of :data:`SECTIONS` (not ``rerun`` or ``provenance``, which the page writes itself).
    subsection : str
        Optional heading the item sits under inside its section.
    caption : str
        Figure caption shown under the image (default: the label).
    """

    kind: Literal["table", "figure"]
    name: str
    label: str
    section: str
    subsection: str = ""
    caption: str = ""
    thesis_values: bool = True  # show the thesis' published cells beside it (a numbered thesis table)

    def __post_init__(self) -> None:
        if self.kind not in ("table", "figure"):
            raise ValueError(f"kind must be 'table' or 'figure' (got {self.kind!r})")
        if self.section not in dict(SECTIONS) or self.section in ("rerun", "provenance"):
            raise ValueError(f"section must be one of {[k for k, _ in SECTIONS[:-2]]} (got {self.section!r})")

    def matches(self, stem: str) -> bool:
        return fnmatch.fnmatchcase(stem, self.name)


def _t(number: int, section: str, subsection: str = "") -> ReportItem:
    return ReportItem("table", f"table_{number:02d}_*", f"Table {number}", section, subsection)


# The thesis' captions (chapters 4 and 5), with what the regenerated figure adds.
FIGURE_CAPTIONS = {
    29: "Example of translation movement using 4HMMs: wrench features, decision vs intent "
    "(0 = translation, 1 = rotation), paths of both grips.",
    30: "Example of rotation movement using 4HMMs.",
    31: "Example of translation followed by rotation using 4HMMs.",
    32: "Fast rotation (left) and slow translation (right): every method's decisions on the same trials.",
    33: "Number of switching mode with different methods. Error bars represent ± deviation of number of switches "
    "across the completed trials (k/n at a bar's foot: completed of all trials; a method with no completed trial in "
    "a task has no bar and is not ranked). Stars indicate significance (Welch's t-test, Holm-corrected per metric).",
    34: "Comparison of accuracies of recognition using different methods. Error bars represent ± deviation of "
    "accuracy across the completed trials (no bar: no completed trial, not ranked). Stars indicate significance "
    "(Welch's t-test, Holm-corrected per metric).",
    35: "Accuracy in fast rotation and slow translation. Error bars represent ± deviation of accuracy across the "
    "completed trials. Stars indicate significance (Welch's t-test, Holm-corrected per metric).",
}


def _f(number: int, section: str, subsection: str = "") -> ReportItem:
    return ReportItem(
        "figure",
        f"figure_{number:02d}_*",
        f"Figure {number}",
        section,
        subsection,
        f"Figure {number}: {FIGURE_CAPTIONS.get(number, '')}".rstrip(": "),
    )


_PER_METHOD = (
    ("2HMMs_OnlyImp (thesis 4.1)", (5, 6, 7)),
    ("2HMMs_RotTra (thesis 4.2)", (9, 10, 11)),
    ("4HMMs (thesis 4.3)", (13, 14, 15)),
    ("SwitchFunc (thesis 4.4)", (16, 17, 18)),
)

FINDINGS_CLAIMS = "table_findings_claims"  # pipeline.evaluation.findings: one row per claim, its verdict and sentence
SIM_VERDICT = "table_sim_validation_verdict"  # pipeline.studies.validate: the out-of-sample checks, a sentence first
THESIS_ITEMS: tuple[ReportItem, ...] = (
    ReportItem("table", FINDINGS_CLAIMS, "The thesis' claims, one by one", "findings", thesis_values=False),
    ReportItem("table", "table_findings", "Every comparison behind the claims", "findings", thesis_values=False),
    _t(4, "selection", "2HMMs_OnlyImp: states × sequence length"),
    ReportItem(
        "figure", selection_figure_stem(GRIDS[4].slug), "Heatmap of Table 4", "selection", "2HMMs_OnlyImp: states × sequence length"
    ),
    _t(8, "selection", "2HMMs_RotTra: states"),
    ReportItem("figure", selection_figure_stem(GRIDS[8].slug), "Heatmap of Table 8", "selection", "2HMMs_RotTra: states"),
    _t(12, "selection", "4HMMs: states per robot mode"),
    ReportItem("figure", selection_figure_stem(GRIDS[12].slug), "Heatmap of Table 12", "selection", "4HMMs: states per robot mode"),
    _f(29, "methods", "Examples with 4HMMs"),
    _f(30, "methods", "Examples with 4HMMs"),
    _f(31, "methods", "Examples with 4HMMs"),
    *(_t(number, "methods", heading) for heading, numbers in _PER_METHOD for number in numbers),
    _t(19, "summaries", "Mode switches"),
    _f(33, "summaries", "Mode switches"),
    _t(20, "summaries", "Accuracy"),
    _f(34, "summaries", "Accuracy"),
    ReportItem(
        "table",
        "table_welch_tests",
        "Tests between methods (Welch, paired t, Wilcoxon; raw and Holm-corrected p)",
        "summaries",
        "Significance",
    ),
    ReportItem("figure", "figure_latency_distributions", "Detection latencies", "summaries", "Detection latency"),
    ReportItem("table", "table_detection_latency", "Detection latency per method and task", "summaries", "Detection latency"),
    _t(21, "fast_slow"),
    _f(32, "fast_slow"),
    _t(22, "fast_slow"),
    _f(35, "fast_slow"),
    _t(23, "fast_slow"),
    _t(24, "fast_slow"),
    ReportItem("table", "table_welch_tests_fast_slow", "Tests between methods, fast rotation and slow translation", "fast_slow"),
    ReportItem("table", SIM_VERDICT, "Out-of-sample checks of the simulation", "validation"),
    ReportItem("table", "table_sim_validation", "Simulated windows against the real kuka2016 windows", "validation"),
    ReportItem(
        "figure",
        "figure_sim_validation",
        "Window statistics, simulated beside real",
        "validation",
        caption="Window mean, |mean|, sd and lag-1 autocorrelation inside a window per feature and intent: "
        "simulated (rotation- and translation-mode training campaigns) beside the real kuka2016 windows.",
    ),
    ReportItem("table", "table_sim_validation_statistics", "Window statistics, simulated beside real (medians, quartiles)", "validation"),
    ReportItem(
        "table",
        "table_sim_calibration",
        "Where the simulated person's and sensor's values come from, beside what the recordings give",
        "validation",
    ),
    ReportItem(
        "table",
        "table_sim_behaviour",
        "The simulated person against the published behaviour (Table 21, section 4.5, how the trials ended)",
        "validation",
    ),
    ReportItem("table", "table_cross_subject", "Cross-subject evaluation: within-subject against leave-one-subject-out", "cross_subject"),
    ReportItem(
        "figure",
        "figure_cross_subject",
        "Per-subject accuracy, within-subject and leave-one-subject-out",
        "cross_subject",
        caption="Window accuracy of each simulated subject's test trials, trained within subject (solid bar, "
        "open dots) and on the other subjects (hatched bar, filled dots), joined per subject; bars "
        "mean ± sd over subjects; Welch's t-test of within against cross (uncorrected).",
    ),
)


def eval_table_items() -> tuple[ReportItem, ...]:
    """The evaluation's tables that :data:`THESIS_ITEMS` does not name, where their own entry of
    :data:`pipeline.report.eval_tables.EVAL_TABLES` puts them (at the end of that section)."""
    from pipeline.report.eval_tables import EVAL_TABLES

    return tuple(
        ReportItem("table", stem, placed.label, placed.section, placed.subsection, thesis_values=False)
        for stem, placed in EVAL_TABLES.items()
        if placed is not None
    )


def real_items(name: str | None) -> tuple[ReportItem, ...]:
    """What the reference kuka2016 dataset ``name`` adds to the page (nothing when there is none)."""
    if name is None:
        return ()
    return (
        ReportItem(
            "table", f"table_08_*_{name}", f"Table 8 on the {name} sequences", "real", "Model selection on the recorded 2016 sequences"
        ),
        ReportItem(
            "figure",
            selection_figure_stem(GRIDS[8].slug, name),
            f"Heatmap of Table 8 ({name})",
            "real",
            "Model selection on the recorded 2016 sequences",
        ),
        ReportItem(
            "table",
            f"table_replay_agreement_{name}",
            f"{name} replay: agreement with the online decisions",
            "real",
            "Replay of the recorded 2016 log",
        ),
        ReportItem(
            "table",
            "table_robot_identification",
            "Robot identification: real log vs simulation",
            "real",
            "Robot identification from the recorded 2016 log",
        ),
        ReportItem(
            "table",
            f"table_variants_{name}",
            f"Recognizer variants on the {name} windows (beyond the thesis; thesis Table 8: 95.8 %)",
            "real",
            "Beyond the thesis: recognizer variants",
        ),
        ReportItem(
            "figure",
            f"figure_variants_window_{name}",
            f"Accuracy against window length ({name})",
            "real",
            "Beyond the thesis: recognizer variants",
            caption=f"Balanced accuracy against window length L on the {name} windows: per L the best cv accuracy "
            "(grouped cross-validation on the train split) and the test accuracy of that variant, the thesis' "
            "setting, and the thesis' 95.8 % (Table 8, 5 states, L = 25).",
        ),
        ReportItem(
            "table",
            f"table_families_{name}",
            f"Classifier families on the {name} windows (beyond the thesis; thesis Table 8: 95.8 %)",
            "real",
            "Beyond the thesis: classifier families",
        ),
        ReportItem(
            "figure",
            f"figure_families_window_{name}",
            f"Classifier families against window length ({name})",
            "real",
            "Beyond the thesis: classifier families",
            caption=f"Balanced accuracy against window length L on the {name} windows for every family: test (solid) and "
            "cv (dashed, grouped cross-validation on the train split), and the thesis' 95.8 % (Table 8, L = 25).",
        ),
    )


STUDY_TABLES = (
    ("replay_accuracy", "accuracy against the labels"),
    ("replay_switches", "mode switches"),
    ("replay_tests", "tests between methods"),
    ("replay_latency", "detection latency"),
)
STUDY_SOURCES = {"own": "with its own models", "sim": "with the simulation's models (sim-to-real)"}


def recorded_items(config: Mapping) -> tuple[ReportItem, ...]:
    """What the study of each labelled recorded dataset (``datasets.<name>.study``) adds to the page."""
    items: list[ReportItem] = []
    for name in recorded_names(config):
        section = config["datasets"][name]
        study = section.get("study") if isinstance(section, Mapping) else None
        if not study:
            continue
        for number, slug in ((n, GRIDS[n].slug) for n in (8, 12)):
            if number in study.get("grids", []):
                items.append(
                    ReportItem(
                        "table",
                        f"table_{number:02d}_{slug}_{name}",
                        f"Table {number} on {name}",
                        "recorded",
                        f"{name}: model selection on its windows",
                        thesis_values=False,
                    )
                )
        for source, key in (("own", "own_methods"), ("sim", "sim_methods")):
            if study.get(key):
                items += [
                    ReportItem(
                        "table",
                        f"table_{table}_{source}_{name}",
                        f"{name} {STUDY_SOURCES[source]}: {what}",
                        "recorded",
                        f"{name}: its test trials replayed {STUDY_SOURCES[source]}",
                        thesis_values=False,
                    )
                    for table, what in STUDY_TABLES
                ]
    return tuple(items)


def recorded_names(config: Mapping) -> tuple[str, ...]:
    """Every recorded dataset of the config (:func:`pipeline.core.config.recorded_dataset_names`)."""
    from pipeline.core.config import recorded_dataset_names

    return tuple(recorded_dataset_names(config))


def expected_items(config: Mapping, reference: str | None) -> tuple[ReportItem, ...]:
    """Every item the page of a run of ``config`` should show: :data:`THESIS_ITEMS`, the evaluation's own
    tables, the reference kuka2016 dataset's (``reference``; None: none) and the recorded datasets' studies'."""
    return THESIS_ITEMS + eval_table_items() + real_items(reference) + recorded_items(config)


def suffixed_datasets(config: Mapping) -> list[str]:
    """The datasets whose files carry a ``_<dataset>`` suffix: every one but the simulated one."""
    from pipeline.core.config import dataset_kind

    return [name for name, section in (config.get("datasets") or {}).items() if dataset_kind(section) != "simulated"]
