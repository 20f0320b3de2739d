"""Recognizer variants on real windows, selected honestly.

The variants are the 2HMMs family's (:mod:`pipeline.studies.variant_family`: feature set, covariance,
states, window, decision rule); this module cross-validates a grid of them on the real windows,
selects one, scores every one on the test split once, and writes the table and the figure.

**Honest selection.** :func:`cross_validate` sees the train split only: grouped, stratified
k-fold (sklearn's ``StratifiedGroupKFold``, shuffled from the config seed) over groups of
windows that share an observation vector (:func:`pipeline.io.kuka2016.overlap_groups`, and windows
of one trial), so no held-out window shares a tick with a training one. ``cv_accuracy`` is the
balanced accuracy of the pooled out-of-fold decisions; the selected variant has the best
cv_accuracy, ties to the simpler (fewer free HMM parameters, then shorter window, then the
plainer decision and feature set). Only then :func:`score_test_split` fits every variant on the
whole train split and decides the test split once: the test split (the seeded 2:1 split, or the
given test files) feeds no choice. The selected variant's cv_accuracy is optimistic (it won
the selection); its test_accuracy is not.

The selected variant, trained as a recognizer (the fifth method, 2HMMs_CV):
:mod:`pipeline.studies.train_variant`.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from fractions import Fraction
from pathlib import Path

import numpy as np

from pipeline.core.trial import LABELLED_INTENTS
from pipeline.core.catalog import TICK_MS
from pipeline.core.atomic import write_bytes_atomic
from pipeline.core.errors import PipelineError
from pipeline.core.tables import Table, write_table
from pipeline.io.kuka2016 import GIVEN_TEST_FILES, overlap_groups
from pipeline.io.segment import stable_rng
from pipeline.io.sequences import SequenceSet, read_sequences
from pipeline.models.hmm import HmmTrainingConfig
from pipeline.models.model_file import HmmParams
from pipeline.models.variant_file import THESIS_ACCURACY, pct
from pipeline.studies.variant_family import (
    DECISIONS,
    DEFAULT_GRID,
    FEATURE_SETS,
    RAW_FEATURES,
    VARIANT_TRAINING,
    GridBlock,
    HmmKey,
    Variant,
    balanced_accuracy_of_decisions,
    expand_grid,
    fit_decision,
    fit_pair,
)

log = logging.getLogger(__name__)

THESIS_STATES, THESIS_WINDOW = 5, 25
# The "format" of a select-variants document (train-variant checks it)
VARIANTS_FORMAT = "pipeline.variants/1"


# --- the data the selection may see -------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TrainWindows:
    """The train split only: the selection never receives anything else."""

    raw: np.ndarray
    intents: np.ndarray
    groups: np.ndarray
    seq_ids: np.ndarray


def window_groups(raw: np.ndarray, trial_ids: np.ndarray) -> np.ndarray:
    """Group of each window: windows sharing an observation vector, or a trial, are one group."""
    labels = overlap_groups(list(raw))
    parent = {g: g for g in range(int(labels.max()) + 1)} if len(labels) else {}

    def root(g: int) -> int:
        while parent[g] != g:
            g = parent[g]
        return g

    first: dict[str, int] = {}
    for label, trial in zip(labels, trial_ids):
        other = first.setdefault(str(trial), int(label))
        a, b = root(int(label)), root(other)
        if a != b:
            parent[max(a, b)] = min(a, b)
    roots = [root(int(g)) for g in labels]
    numbering: dict[int, int] = {}
    return np.array([numbering.setdefault(r, len(numbering)) for r in roots], dtype=np.int64)


def train_windows(data: SequenceSet) -> TrainWindows:
    mask = (data.frame["split"] == "train").to_numpy()
    raw = data.arrays[mask]
    return TrainWindows(
        raw,
        data.frame["intent"].to_numpy()[mask],
        window_groups(raw, data.frame["trial_id"].to_numpy()[mask]),
        data.frame["seq_id"].to_numpy()[mask],
    )


def grouped_folds(train: TrainWindows, n_folds: int, seed: int) -> list[np.ndarray]:
    """Fold index arrays (held-out positions in ``train``); stratified by intent, grouped, seeded."""
    from sklearn.model_selection import StratifiedGroupKFold

    n_groups = {i: len(np.unique(train.groups[train.intents == i])) for i in LABELLED_INTENTS}
    if min(n_groups.values()) < n_folds:
        raise PipelineError("variants", "folds", f"expected at least {n_folds} groups of train windows per intent, got {n_groups}")
    splitter = StratifiedGroupKFold(
        n_splits=n_folds, shuffle=True, random_state=int(stable_rng(seed, "variants-folds").integers(2**31 - 1))
    )
    return [held for _, held in splitter.split(np.zeros(len(train.intents)), train.intents, train.groups)]


# --- cross-validation and selection (train split only) -----------------------------------------------------


def cross_validate(
    variants: Sequence[Variant], train: TrainWindows, folds: Sequence[np.ndarray], config: HmmTrainingConfig, seed: int
) -> dict[str, Fraction]:
    """Balanced accuracy of pooled out-of-fold decisions for every variant (sees ``train`` only)."""
    by_key: dict[HmmKey, list[Variant]] = {}
    for v in variants:
        by_key.setdefault(v.hmm, []).append(v)
    n = len(train.intents)
    out: dict[str, Fraction] = {}
    for key, members in sorted(by_key.items()):
        rotation = {v.name: np.zeros(n, dtype=bool) for v in members}
        for f, held in enumerate(folds):
            fit = np.setdiff1d(np.arange(n), held)
            pair = fit_pair(key, train.raw[fit], train.intents[fit], config, label=f"cv fold {f}")
            ll_fit, ll_held = pair.log_likelihoods(train.raw[fit]), pair.log_likelihoods(train.raw[held])
            for v in members:
                decision = fit_decision(v.decision, ll_fit, train.intents[fit], seed)
                rotation[v.name][held] = decision.rotation(ll_held)
        for v in members:
            out[v.name] = balanced_accuracy_of_decisions(train.intents, rotation[v.name])
    return out


def select_variant(variants: Sequence[Variant], cv: Mapping[str, Fraction]) -> Variant:
    """Best cv_accuracy; ties → the simpler (:meth:`Variant.simplicity`)."""
    return min(variants, key=lambda v: (-cv[v.name], v.simplicity()))


def score_test_split(
    variants: Sequence[Variant], train: TrainWindows, test_raw: np.ndarray, test_intents: np.ndarray, config: HmmTrainingConfig, seed: int
) -> tuple[dict[str, Fraction], dict[str, dict]]:
    """Each variant fitted on the whole train split, the test windows decided once."""
    by_key: dict[HmmKey, list[Variant]] = {}
    for v in variants:
        by_key.setdefault(v.hmm, []).append(v)
    accuracy: dict[str, Fraction] = {}
    fitted: dict[str, dict] = {}
    for key, members in sorted(by_key.items()):
        pair = fit_pair(key, train.raw, train.intents, config, label="final")
        ll_train, ll_test = pair.log_likelihoods(train.raw), pair.log_likelihoods(test_raw)
        for v in members:
            decision = fit_decision(v.decision, ll_train, train.intents, seed)
            accuracy[v.name] = balanced_accuracy_of_decisions(test_intents, decision.rotation(ll_test))
            fitted[v.name] = {
                "scaler": {"mean": list(pair.scaler.mean), "sd": list(pair.scaler.sd)},
                "decision": decision.to_json_dict(),
                "pair": pair,
            }
    return accuracy, fitted


def _params_json(params: HmmParams) -> dict:
    return {
        "startprob": np.asarray(params.startprob).tolist(),
        "transmat": np.asarray(params.transmat).tolist(),
        "means": np.asarray(params.means).tolist(),
        "covars": np.asarray(params.covars).tolist(),
    }


def run_variants(
    data: SequenceSet, config: HmmTrainingConfig, *, grid: Sequence[GridBlock] = DEFAULT_GRID, n_folds: int = 3, seed: int | None = None
) -> dict:
    """Cross-validate the grid on the train split, select, then score every variant on the test split once."""
    seed = config.seed if seed is None else seed
    if data.features != RAW_FEATURES:
        raise PipelineError(data.source, "metadata.features", f"expected {list(RAW_FEATURES)}, got {list(data.features)}")
    split = data.frame["split"].to_numpy()
    intents = data.frame["intent"].to_numpy()
    for s in ("train", "test"):
        for i in LABELLED_INTENTS:
            if not np.any((split == s) & (intents == i)):
                raise PipelineError(data.source, "split", f"expected {s} windows of intent {i!r}, got none")
    variants = expand_grid(grid, data.window)
    train = train_windows(data)
    folds = grouped_folds(train, n_folds, seed)
    cv = cross_validate(variants, train, folds, config, seed)
    selected = select_variant(variants, cv)
    test_mask = split == "test"
    test, fitted = score_test_split(variants, train, data.arrays[test_mask], intents[test_mask], config, seed)
    chosen = fitted[selected.name]
    rows = [
        {
            "variant": v.name,
            "features": v.hmm.features,
            "covariance": v.hmm.covariance,
            "states": v.hmm.states,
            "window": v.hmm.window,
            "decision": v.decision,
            "n_parameters": v.hmm.n_parameters(),
            "cv_accuracy": float(cv[v.name]),
            "test_accuracy": float(test[v.name]),
            "selected": v is selected,
        }
        for v in variants
    ]
    return {
        "format": VARIANTS_FORMAT,
        "source": data.source.name,
        "split": data.split_note or f"split column of {data.source.name}",
        "held_out": "given test files" if data.split_note == GIVEN_TEST_FILES else "seeded 2:1 split over groups of overlapping lines",
        "raw_window": data.window,
        "features": list(data.features),
        "feature_sets": {k: fs.label for k, fs in FEATURE_SETS.items()},
        "grid": [
            {
                "features": list(b.features),
                "covariances": list(b.covariances),
                "states": list(b.states),
                "windows": list(b.windows),
                "decisions": list(b.decisions),
            }
            for b in grid
        ],
        "n_folds": n_folds,
        "folds": [
            {
                "seq_ids": train.seq_ids[held].tolist(),
                "n": {i: int(np.sum(train.intents[held] == i)) for i in LABELLED_INTENTS},
                "groups": int(len(np.unique(train.groups[held]))),
            }
            for held in folds
        ],
        "windows": {s: {i: int(np.sum((split == s) & (intents == i))) for i in LABELLED_INTENTS} for s in ("train", "test")},
        "train_groups": {i: int(len(np.unique(train.groups[train.intents == i]))) for i in LABELLED_INTENTS},
        "seed": seed,
        "config": config.to_json_dict(),
        "variants": rows,
        "selected": {
            "variant": selected.name,
            "cv_accuracy": float(cv[selected.name]),
            "test_accuracy": float(test[selected.name]),
            "window": selected.hmm.window,
            "scaler": chosen["scaler"],
            "decision": chosen["decision"],
            "models": {i: _params_json(chosen["pair"].models[i]) for i in LABELLED_INTENTS},
        },
        "thesis": {"accuracy_percent": THESIS_ACCURACY, "states": THESIS_STATES, "window": THESIS_WINDOW, "table": 8},
    }


# --- table, figure, files ---------------------------------------------------------------------------------

TABLE_COLUMNS = ("variant", "features", "covariance", "states", "window", "cv_accuracy", "test_accuracy", "selected")


def variants_table(document: dict, dataset: str = "kuka2016") -> Table:
    rows = tuple(
        (
            r["variant"],
            r["features"],
            r["covariance"],
            str(r["states"]),
            str(r["window"]),
            pct(r["cv_accuracy"]),
            pct(r["test_accuracy"]),
            "yes" if r["selected"] else "",
        )
        for r in document["variants"]
    )
    sel = document["selected"]
    w = document["windows"]
    thesis_row = next(
        (
            r
            for r in document["variants"]
            if r["features"] == "thesis"
            and r["covariance"] == "full"
            and r["states"] == THESIS_STATES
            and r["window"] == THESIS_WINDOW
            and r["decision"] == "ll"
        ),
        None,
    )
    notes = [
        f"Selected by cross-validation on the train split only: {sel['variant']}, window L = {sel['window']} ticks "
        f"({sel['window'] * TICK_MS} ms), cv accuracy {pct(sel['cv_accuracy'])} %, accuracy on the held-out windows "
        f"{pct(sel['test_accuracy'])} % (thesis, Table 8: {THESIS_ACCURACY} % with 5 states, L = 25, ty, tz, fx).",
        f"Held out: {document['held_out']} ({document['split']}); test windows rotation / translation "
        f"{w['test']['rotation']} / {w['test']['translation']}, touched once, after the selection, for test_accuracy; "
        f"train windows {w['train']['rotation']} / {w['train']['translation']} in "
        f"{document['train_groups']['rotation']} / {document['train_groups']['translation']} groups of overlapping lines.",
        f"cv_accuracy: balanced accuracy of the pooled out-of-fold decisions of {document['n_folds']}-fold cross-validation "
        "stratified by intent and grouped by overlap group (no held-out window shares an observation with a training one), "
        f"seed {document['seed']}; test_accuracy: balanced accuracy on the test split of the variant fitted on the whole "
        "train split. The selected variant's cv_accuracy won the selection (optimistic); its test_accuracy did not.",
        "variant = features/covariance/states/window/decision. Features: "
        + "; ".join(f"{k} = {v}" for k, v in document["feature_sets"].items())
        + "; standardisation fitted on the training windows of each fit (both intents pooled). Decision: ll = "
        "rotation iff LL_R > LL_T (the thesis' rule); threshold = on (LL_R − LL_T)/L, chosen on the training windows; "
        "logistic = a logistic regression on (LL_R/L, LL_T/L) fitted on the training windows.",
        "Covariance: full trains with the project's batched Baum-Welch (train_hmm); diag and tied with hmmlearn's "
        "GaussianHMM from the same k-means initialisation. Training here: "
        f"{document['config']['n_restarts']} restart(s), at most {document['config']['n_iter']} Baum-Welch iterations "
        "(fewer than the grids', to keep the whole grid near a minute).",
        f"The kuka2016 Jahmm files hold only ty, tz, fx in windows of exactly {document['raw_window']} ticks: the feature "
        "sets are subsets and derivations of those three channels (no fy, fz, tx), and window length means the last L "
        f"ticks of each window, 5 to {document['raw_window']} (not 35); a set with first differences needs one tick "
        f"before its window, so its longest window is {document['raw_window'] - 1} (grid value 25 skipped)."
        + (
            f" The thesis' setting (thesis/full/S5/L25/ll) scores cv {pct(thesis_row['cv_accuracy'])} %, "
            f"test {pct(thesis_row['test_accuracy'])} % here."
            if thesis_row
            else ""
        ),
    ]
    return Table(
        None,
        f"variants_{dataset}",
        f"Recognizer variants on the {dataset} windows, selected by grouped cross-validation on the train split",
        TABLE_COLUMNS,
        rows,
        tuple(notes),
        align="lllrrrrl",
    )


def variants_figure(document: dict):
    """Best cv and test accuracy per window length (over the other choices), and the selected variant's family."""
    from matplotlib.figure import Figure

    rows = document["variants"]
    windows = sorted({r["window"] for r in rows})
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    best_cv = [max(r["cv_accuracy"] for r in rows if r["window"] == w) for w in windows]
    # The test accuracy of each window's best-by-cv variant (chosen without the test split).
    chosen = [
        min((r for r in rows if r["window"] == w), key=lambda r: (-r["cv_accuracy"], r["n_parameters"], DECISIONS.index(r["decision"])))
        for w in windows
    ]
    ax.plot(windows, [100 * v for v in best_cv], "o-", color="#1F77B4", label="best cv accuracy (train split)")
    ax.plot(windows, [100 * r["test_accuracy"] for r in chosen], "s--", color="#D62728", label="test accuracy of that variant (held out)")
    thesis = [
        r
        for r in rows
        if r["features"] == "thesis" and r["covariance"] == "full" and r["states"] == THESIS_STATES and r["decision"] == "ll"
    ]
    if thesis:
        thesis = sorted(thesis, key=lambda r: r["window"])
        ax.plot(
            [r["window"] for r in thesis],
            [100 * r["test_accuracy"] for r in thesis],
            "^:",
            color="#7F7F7F",
            label="thesis setting (ty, tz, fx, full, 5 states, LL), test",
        )
    ax.axhline(THESIS_ACCURACY, color="black", lw=1, ls="-.", label=f"thesis Table 8: {THESIS_ACCURACY} % (L = 25)")
    sel = document["selected"]
    ax.plot([sel["window"]], [100 * sel["test_accuracy"]], "*", ms=14, color="#2CA02C", label=f"selected {sel['variant']}, test")
    ax.set_xlabel("window length L (ticks of 40 ms; lower bound of detection latency)")
    ax.set_ylabel("balanced accuracy (%)")
    ax.set_xticks(windows)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return fig


def check_study_arguments(dataset: str, n_folds: int) -> None:
    """The arguments of a study selected by grouped CV (variants, families): a file-name-safe dataset, 2+ folds."""
    import re

    if not re.fullmatch(r"[a-z0-9_]+", dataset):
        raise PipelineError("command line", "--dataset", f"expected a name of [a-z0-9_], got {dataset!r}")
    if n_folds < 2:
        raise PipelineError("command line", "--folds", f"expected at least 2, got {n_folds}")


def write_study_outputs(document: dict, table: Table, fig, table_stem: str | Path, figure_stem: str | Path, out_json: str | Path) -> None:
    """A study's table, figure (PNG + SVG) and JSON document (keys sorted: the same input, the same bytes)."""
    from pipeline.report.figure_style import save_figure

    write_table(table, table_stem)
    try:
        save_figure(fig, figure_stem)
    finally:
        fig.clear()
    write_bytes_atomic(Path(out_json), (json.dumps(document, indent=1, sort_keys=True) + "\n").encode("utf-8"))


def run(
    sequences: str | Path,
    out_json: str | Path,
    table_stem: str | Path,
    figure_stem: str | Path,
    config: HmmTrainingConfig,
    *,
    n_folds: int = 3,
    dataset: str = "kuka2016",
) -> dict:
    """Read the sequences, run :func:`run_variants`, write the JSON, the table and the figure."""
    check_study_arguments(dataset, n_folds)
    data = read_sequences(sequences)
    config = replace(config, **VARIANT_TRAINING)
    started = time.perf_counter()
    document = run_variants(data, config, n_folds=n_folds)
    log.info("variants: %d cross-validated and tested in %.1f s", len(document["variants"]), time.perf_counter() - started)
    document["source"] = Path(sequences).as_posix()
    write_study_outputs(document, variants_table(document, dataset), variants_figure(document), table_stem, figure_stem, out_json)
    return document


__all__ = ["VARIANTS_FORMAT", "run", "run_variants"]
