"""Model-selection grid cells (thesis 4.1–4.3, Tables 4, 8, 12): balance, train, score, read.

A grid cell is one method, one column of its table (a window length for Table 4, a robot mode for
Table 12) and one number of states. :func:`run_cell` (or :func:`run_cells` for a few at once, so a
workflow job covers a small group) trains the rotation and the translation model on the ``train``
split of the cell's training conditions and scores the ``test`` split of the same conditions, both
**balanced per intent** (:func:`balance_windows`: as many windows of each intent, drawn seeded within
each split and condition, as the thesis used 60 + 30 sequences per intent, section 3.3.1). A test
window is right when its higher-likelihood model has its intent (rotation only when
``LL(O|λ_R) > LL(O|λ_T)``, as the recognizers decide); the cell records accuracy, balanced accuracy,
per-intent recall, the majority-class baseline, the windows used (counts, ``seq_id`` ranges and
their hash) and the zeros of each model's π and A. It writes ``cell.json``, ``model_rotation.json``
and ``model_translation.json`` into the cell's folder; the sequences file stays the full data.

:func:`read_cell` reads a ``cell.json`` back and :func:`balanced_accuracy` is the number a cell is
ranked by, for the selection rule (:mod:`pipeline.models.selection`) and the grid tables
(:mod:`pipeline.report.grid_tables`).

Methods and the robot modes their training data comes from (thesis Table 3):
``2HMMs_OnlyImp`` ← impedance; ``2HMMs_RotTra`` ← rotation and translation pooled (``rottra``
for the kuka2016 files, which are pooled already); ``4HMMs`` ← one pair per mode, the table's
columns being the modes.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import polars as pl

from pipeline.core.catalog import HMM_METHODS
from pipeline.core.errors import ConfigError, PipelineError
from pipeline.core.fileio import sha256_file
from pipeline.models.hmm import HmmTrainingConfig, library_versions, train_hmm
from pipeline.models.model_file import HmmModel, HmmParams, canonical_json, json_sha256, model_to_bytes, write_bytes_atomic
from pipeline.models.scoring import score_sequences
from pipeline.io.sequences import SPLITS, SequenceSet, read_sequences
from pipeline.io.segment import stable_rng
from pipeline.core.trial import LABELLED_INTENTS

log = logging.getLogger(__name__)

CELL_FORMAT = "pipeline.grid_cell/2"
CELL_FILE = "cell.json"


def model_file_name(intent: str) -> str:
    """File name of a cell's model for ``intent``: ``model_<intent>.json``."""
    return f"model_{intent}.json"


def default_conditions(method: str, column: str | None = None, *, pooled_name: str | None = None) -> tuple[str, ...]:
    """Training conditions of a method (thesis Table 3).

    Parameters
    ----------
    method : str
        One of :data:`pipeline.core.catalog.HMM_METHODS`.
    column : str, optional
        For ``4HMMs``, the robot mode of the pair (``"rotation"`` or ``"translation"``).
    pooled_name : str, optional
        For ``2HMMs_RotTra`` on a dataset whose files are pooled already (kuka2016: ``"rottra"``).
    """
    if method == "2HMMs_OnlyImp":
        return ("impedance",)
    if method == "2HMMs_RotTra":
        return (pooled_name,) if pooled_name else ("rotation", "translation")
    if method == "4HMMs":
        if column not in ("rotation", "translation"):
            raise ConfigError("4HMMs", "column", f"expected the robot mode 'rotation' or 'translation', got {column!r}")
        return (column,)
    raise ConfigError("select", "method", f"expected one of {HMM_METHODS}, got {method!r}")


# --- one grid cell --------------------------------------------------------------------------


@dataclass(frozen=True)
class GridCell:
    """Where a cell sits in its table, and what it trains on.

    Attributes
    ----------
    method : str
        One of :data:`pipeline.core.catalog.HMM_METHODS`.
    column : str
        The table column: the window length for Table 4 (``"25"``), the mode for Table 12
        (``"rotation"``), any fixed key for a one-column table (Table 8: ``"25"``).
    n_states : int
    conditions : tuple of str
        Training (and test) conditions, see :func:`default_conditions`.
    """

    method: str
    column: str
    n_states: int
    conditions: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.method not in HMM_METHODS:
            raise ConfigError("grid cell", "method", f"expected one of {HMM_METHODS}, got {self.method!r}")
        if not self.column:
            raise ConfigError("grid cell", "column", "expected a non-empty key")
        if isinstance(self.n_states, bool) or not isinstance(self.n_states, int) or self.n_states < 1:
            raise ConfigError("grid cell", "n_states", f"expected a positive integer, got {self.n_states!r}")
        if not self.conditions:
            raise ConfigError("grid cell", "conditions", "expected at least one condition")

    @property
    def label(self) -> str:
        return f"{self.method}/{self.column}/{self.n_states} states"


@dataclass(frozen=True, eq=False)
class CellOutcome:
    """A trained cell: its result document (``cell.json``) and its two models."""

    result: dict[str, Any]
    models: dict[str, HmmModel]


# --- balancing and test metrics -------------------------------------------------------------

BALANCE_RULE = (
    "balanced per intent: in each split and condition every intent keeps as many windows as the rarest intent "
    "has there, a seeded draw without replacement (stable_rng(seed, 'balance', condition, split, intent)) from "
    "that split's windows, so the per-trial split is kept"
)
# Transition or start probabilities below this are reported as negligible in cell.json: a factor
# of 1e-10 costs a window 23 nats, more than any decision margin seen in the grids.
NEGLIGIBLE_PROBABILITY = 1e-10


def id_ranges(ids: Sequence[int]) -> str:
    """Sorted distinct integers as ranges: ``[0, 1, 2, 5, 7, 8] → "0-2,5,7-8"`` (``""`` for none)."""
    values = [int(v) for v in ids]
    if any(b <= a for a, b in zip(values, values[1:])):
        raise ValueError("ids must be sorted and distinct")
    parts: list[str] = []
    i = 0
    while i < len(values):
        j = i
        while j + 1 < len(values) and values[j + 1] == values[j] + 1:
            j += 1
        parts.append(str(values[i]) if i == j else f"{values[i]}-{values[j]}")
        i = j + 1
    return ",".join(parts)


def parse_id_ranges(text: str) -> list[int]:
    """Inverse of :func:`id_ranges`."""
    ids: list[int] = []
    for part in filter(None, text.split(",")):
        first, _, last = part.partition("-")
        ids.extend(range(int(first), int(last or first) + 1))
    return ids


@dataclass(frozen=True, eq=False)
class BalancedWindows:
    """The windows one cell trains and tests on, after balancing per intent.

    Attributes
    ----------
    seq_ids : dict of str to ndarray of int64
        Per split (``"train"``, ``"test"``), the sorted ``seq_id`` of every window used.
    available, used : dict
        ``{split: {condition: {intent: count}}}`` before and after balancing.
    seed : int
        The config seed the draws come from.
    """

    seq_ids: dict[str, np.ndarray]
    available: dict[str, dict[str, dict[str, int]]]
    used: dict[str, dict[str, dict[str, int]]]
    seed: int

    def per_intent(self, which: str, split: str) -> dict[str, int]:
        """``available`` or ``used`` counts of one split summed over the conditions, per intent."""
        counts = getattr(self, which)[split]
        return {intent: sum(by_intent[intent] for by_intent in counts.values()) for intent in LABELLED_INTENTS}

    def to_json_dict(self) -> dict[str, Any]:
        ids = {split: [int(i) for i in self.seq_ids[split]] for split in SPLITS}
        return {
            "rule": BALANCE_RULE,
            "seed": self.seed,
            "available": self.available,
            "used": self.used,
            "seq_ids": {split: id_ranges(ids[split]) for split in SPLITS},
            # json_sha256 of {"test": [...], "train": [...]}: the seq_ids of the sequences file used.
            "seq_ids_sha256": json_sha256(ids),
        }


def balance_windows(frame: pl.DataFrame, conditions: Sequence[str], seed: int) -> BalancedWindows:
    """Draw, per split and condition, the same number of windows of every intent (pure).

    The thesis trained and tested each intent on as many sequences (60 + 30 per intent, section
    3.3.1); an imbalanced test split lets "always the majority intent" look accurate. In each
    (split, condition) every intent keeps ``min`` over intents of its count there: the rarest
    intent keeps all its windows, the others a draw without replacement from
    ``stable_rng(seed, "balance", condition, split, intent)``. Windows are drawn within their split,
    so a window of a test trial never enters training; every cell of a grid column (any number
    of states) draws the same windows, and a condition draws the same windows in every method.

    Parameters
    ----------
    frame : polars.DataFrame
        One row per window: ``seq_id, condition, intent, split`` (:attr:`SequenceSet.frame`).
    conditions : sequence of str
        The cell's conditions; windows of other conditions are not used.
    seed : int
    """
    available: dict[str, dict[str, dict[str, int]]] = {}
    used: dict[str, dict[str, dict[str, int]]] = {}
    seq_ids: dict[str, np.ndarray] = {}
    ids_all = frame["seq_id"].to_numpy()
    condition_all = frame["condition"].to_numpy()
    intent_all = frame["intent"].to_numpy()
    split_all = frame["split"].to_numpy()
    for split in SPLITS:
        available[split], used[split] = {}, {}
        chosen: list[np.ndarray] = []
        for condition in conditions:
            pools = {
                intent: np.sort(ids_all[(condition_all == condition) & (split_all == split) & (intent_all == intent)])
                for intent in LABELLED_INTENTS
            }
            n_keep = min(len(pool) for pool in pools.values())
            available[split][condition] = {intent: int(len(pool)) for intent, pool in pools.items()}
            used[split][condition] = {intent: int(n_keep) for intent in LABELLED_INTENTS}
            for intent, pool in pools.items():
                if len(pool) > n_keep:
                    order = stable_rng(seed, "balance", condition, split, intent).permutation(len(pool))
                    pool = pool[order[:n_keep]]
                chosen.append(pool)
        seq_ids[split] = np.sort(np.concatenate(chosen)) if chosen else np.empty(0, dtype=np.int64)
    return BalancedWindows(seq_ids=seq_ids, available=available, used=used, seed=int(seed))


def intent_metrics(truth: np.ndarray, predicted: np.ndarray) -> dict[str, Any]:
    """Accuracy, balanced accuracy, per-intent recall and the majority-class baseline (pure).

    ``truth`` and ``predicted`` hold intents, shape (n,). Balanced accuracy is the mean recall
    over the intents present in ``truth``; the majority-class baseline is the accuracy of always
    answering the most frequent intent of ``truth`` (ties: the first of :data:`LABELLED_INTENTS`).
    Shares are floats of the exact fractions.
    """
    truth, predicted = np.asarray(truth), np.asarray(predicted)
    correct = predicted == truth
    per_intent: dict[str, dict[str, Any]] = {}
    for intent in LABELLED_INTENTS:
        n = int(np.sum(truth == intent))
        k = int(np.sum(correct & (truth == intent)))
        per_intent[intent] = {"n_test": n, "n_correct": k, "recall": float(Fraction(k, n)) if n else None}
    n_test = int(len(truth))
    counts = {intent: per_intent[intent]["n_test"] for intent in LABELLED_INTENTS}
    majority = max(LABELLED_INTENTS, key=lambda intent: (counts[intent], -LABELLED_INTENTS.index(intent)))
    present = [(v["n_correct"], v["n_test"]) for v in per_intent.values() if v["n_test"]]
    return {
        "n_test": n_test,
        "n_correct": int(np.sum(correct)),
        "accuracy": float(Fraction(int(np.sum(correct)), n_test)) if n_test else None,
        "balanced_accuracy": float(mean_recall(present)) if present else None,
        "majority_intent": majority,
        "majority_baseline": float(Fraction(counts[majority], n_test)) if n_test else None,
        "intents": per_intent,
    }


def probability_zeros(params: HmmParams) -> dict[str, int]:
    """Exact zeros and negligible entries (< :data:`NEGLIGIBLE_PROBABILITY`, zeros included) of π and A.

    A transition the k-means labels never showed is counted as 0 at initialisation, and
    Baum–Welch never revives a zero (see :mod:`pipeline.models.hmm`), so most of a many-state model's
    transition matrix can be structurally zero.
    """
    transmat, startprob = np.asarray(params.transmat), np.asarray(params.startprob)
    return {
        "transmat_entries": int(transmat.size),
        "transmat_zeros": int(np.count_nonzero(transmat == 0)),
        "transmat_negligible": int(np.count_nonzero(transmat < NEGLIGIBLE_PROBABILITY)),
        "startprob_entries": int(startprob.size),
        "startprob_zeros": int(np.count_nonzero(startprob == 0)),
        "startprob_negligible": int(np.count_nonzero(startprob < NEGLIGIBLE_PROBABILITY)),
    }


def train_cell(data: SequenceSet, cell: GridCell, config: HmmTrainingConfig) -> CellOutcome:
    """Train the intent pair of one cell on balanced windows and score it (pure: no files written).

    The cell's windows are balanced per intent by :func:`balance_windows` (seeded by
    ``config.seed``); the models train on the balanced ``train`` windows and are scored on the
    balanced ``test`` windows, whose accuracy (``n_correct / n_test``) then equals the balanced
    accuracy. ``all_test_windows`` in the result scores every test window of the cell's
    conditions as well, with its own balanced accuracy and majority-class baseline.

    Raises
    ------
    PipelineError
        If the cell's conditions have no train or no test sequences of an intent, before or
        after balancing.
    """
    for split in SPLITS:
        for intent in LABELLED_INTENTS:
            n = len(data.select(conditions=cell.conditions, split=split, intent=intent))
            if n == 0:
                present = sorted(set(data.frame["condition"].unique().to_list()))
                raise PipelineError(
                    data.source,
                    "condition",
                    f"expected {split} sequences of intent {intent!r} in condition(s) {list(cell.conditions)} "
                    f"for {cell.label}, got none (conditions present: {present})",
                )
    windows = balance_windows(data.frame, cell.conditions, config.seed)
    for split in SPLITS:
        if not len(windows.seq_ids[split]):
            raise PipelineError(
                data.source,
                "condition",
                f"expected {split} sequences of both intents in one of the condition(s) {list(cell.conditions)} "
                f"for {cell.label}, got none after balancing per condition (available: {windows.available[split]})",
            )
    seq_id = data.frame["seq_id"].to_numpy()
    intent_of = data.frame["intent"].to_numpy()
    used = {split: np.isin(seq_id, windows.seq_ids[split]) for split in SPLITS}
    versions = library_versions()
    models: dict[str, HmmModel] = {}
    for intent in LABELLED_INTENTS:
        train = data.arrays[used["train"] & (intent_of == intent)]
        trained = train_hmm(train, cell.n_states, config, label=f"{data.source}: {cell.label}: {intent}")
        models[intent] = HmmModel(
            params=trained.params,
            features=data.features,
            window=data.window,
            intent=intent,
            conditions=cell.conditions,
            method=cell.method,
            training=trained.record,
            library_versions=versions,
        )

    def decide(arrays: np.ndarray) -> np.ndarray:
        ll_rotation = score_sequences(models["rotation"].params, arrays)
        ll_translation = score_sequences(models["translation"].params, arrays)
        # The recognizers' rule (DESIGN.md): rotation only when LL(O|λ_R) > LL(O|λ_T).
        return np.where(ll_rotation > ll_translation, "rotation", "translation")

    scored = intent_metrics(intent_of[used["test"]], decide(data.arrays[used["test"]]))
    all_test = data.frame["condition"].is_in(list(cell.conditions)).to_numpy() & (data.frame["split"] == "test").to_numpy()
    everything = intent_metrics(intent_of[all_test], decide(data.arrays[all_test]))
    per_intent = {
        intent: {
            **scored["intents"][intent],
            "n_train": int(np.sum(used["train"] & (intent_of == intent))),
            "train_log_likelihood": models[intent].training.log_likelihood,
            "converged": models[intent].training.converged,
            "n_iter": models[intent].training.n_iter,
            "restart": models[intent].training.restart,
            "floor_events": len(models[intent].training.floor_events),
            **probability_zeros(models[intent].params),
        }
        for intent in LABELLED_INTENTS
    }
    result = {
        "format": CELL_FORMAT,
        "method": cell.method,
        "column": cell.column,
        "n_states": cell.n_states,
        "conditions": list(cell.conditions),
        "window": data.window,
        "features": list(data.features),
        "n_test": scored["n_test"],
        "n_correct": scored["n_correct"],
        "accuracy": scored["accuracy"],
        "balanced_accuracy": scored["balanced_accuracy"],
        "majority_intent": scored["majority_intent"],
        "majority_baseline": scored["majority_baseline"],
        "intents": per_intent,
        "windows": windows.to_json_dict(),
        "all_test_windows": everything,
        "negligible_probability": NEGLIGIBLE_PROBABILITY,
        "sequences_file": data.source.name,
        "split": data.split_note or f"split column of {data.source.name}",
        "config": config.to_json_dict(),
        "config_sha256": config.sha256(),
        "library_versions": versions,
    }
    return CellOutcome(result=result, models=models)


def run_cell(
    sequences: Path,
    out_dir: Path,
    *,
    method: str,
    column: str,
    n_states: int,
    config: HmmTrainingConfig,
    conditions: Sequence[str] | None = None,
) -> Path:
    """Train and score one grid cell; write ``cell.json`` and the two model files.

    Parameters
    ----------
    sequences : Path
        A ``sequences.parquet`` (for Table 4, the file of this cell's window length).
    out_dir : Path
        The cell's folder; receives ``cell.json``, ``model_rotation.json``,
        ``model_translation.json`` (suggested: ``processed/<dataset>/grid/<method>/<column>/states_<n>``).
    method, column, n_states
        See :class:`GridCell`.
    config : HmmTrainingConfig
    conditions : sequence of str, optional
        Training conditions; default :func:`default_conditions` (``column`` is the mode for
        4HMMs; for 2HMMs_RotTra a file whose only condition is ``rottra`` uses that).

    Returns
    -------
    Path
        ``out_dir / "cell.json"`` (written last, so its presence means the cell is complete).
    """
    data = read_sequences(sequences)
    if conditions is None:
        present = set(data.frame["condition"].unique().to_list())
        # Files that are pooled already (kuka2016) name their condition "rottra".
        pooled = "rottra" if method == "2HMMs_RotTra" and present == {"rottra"} else None
        conditions = default_conditions(method, column, pooled_name=pooled)
    cell = GridCell(method=method, column=str(column), n_states=int(n_states), conditions=tuple(conditions))
    outcome = train_cell(data, cell, config)
    # With the seq_ids in the cell, this pins the exact windows the cell used.
    outcome.result["sequences_sha256"] = sha256_file(sequences)
    out_dir = Path(out_dir)
    for intent, model in outcome.models.items():
        data = model_to_bytes(model)
        write_bytes_atomic(out_dir / model_file_name(intent), data)
    cell_path = out_dir / CELL_FILE
    write_bytes_atomic(cell_path, canonical_json(outcome.result).encode("utf-8"))
    log.info("%s: %s: accuracy %d/%d", sequences, cell.label, outcome.result["n_correct"], outcome.result["n_test"])
    return cell_path


def run_cells(
    sequences: Path,
    out_root: Path,
    *,
    method: str,
    column: str,
    states: Sequence[int],
    config: HmmTrainingConfig,
    conditions: Sequence[str] | None = None,
) -> list[Path]:
    """:func:`run_cell` for several numbers of states of one column (one job for a small group).

    Cell ``n`` goes to ``out_root / f"states_{n}"``; returns the ``cell.json`` paths in ``states`` order.
    """
    if not states or len(set(states)) != len(states):
        raise ConfigError("select", "states", f"expected distinct numbers of states, got {list(states)}")
    return [
        run_cell(sequences, Path(out_root) / f"states_{n}", method=method, column=column, n_states=n, config=config, conditions=conditions)
        for n in states
    ]


# --- reading cells --------------------------------------------------------------------------


def read_cell(path: Path | str) -> dict[str, Any]:
    """Read a ``cell.json`` and check the fields selection and tables rely on.

    Required: ``method, column, n_states, window, n_test, n_correct``. The per-intent counts
    (``intents.<intent>.n_test``, ``n_correct``) that balanced accuracy needs are checked when
    present; a cell without them ranks by its accuracy.
    """
    path = Path(path)
    try:
        result = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise PipelineError(path, "", f"expected a grid-cell JSON file, got {exc.__class__.__name__}: {exc}") from None
    if not isinstance(result, dict) or result.get("format") != CELL_FORMAT:
        raise PipelineError(
            path, "format", f"expected {CELL_FORMAT!r}, got {result.get('format') if isinstance(result, dict) else result!r}"
        )
    for key, kind in (("method", str), ("column", str), ("n_states", int), ("window", int), ("n_test", int), ("n_correct", int)):
        if not isinstance(result.get(key), kind) or isinstance(result.get(key), bool):
            raise PipelineError(path, key, f"expected {kind.__name__}, got {result.get(key)!r}")
    if not 0 < result["n_test"] or not 0 <= result["n_correct"] <= result["n_test"]:
        raise PipelineError(path, "n_correct", f"expected 0..n_test ({result['n_test']}), got {result['n_correct']}")
    if "intents" in result:
        intents = result["intents"]
        if not isinstance(intents, dict) or set(intents) != set(LABELLED_INTENTS):
            raise PipelineError(path, "intents", f"expected a mapping of {list(LABELLED_INTENTS)}, got {intents!r:.80}")
        for intent in LABELLED_INTENTS:
            counts = intents[intent]
            n, k = (counts.get("n_test"), counts.get("n_correct")) if isinstance(counts, dict) else (None, None)
            if any(not isinstance(v, int) or isinstance(v, bool) for v in (n, k)) or not 0 <= k <= n:
                raise PipelineError(path, f"intents.{intent}.n_correct", f"expected integers 0 <= n_correct <= n_test, got {n!r}, {k!r}")
        if (
            sum(intents[i]["n_test"] for i in LABELLED_INTENTS) != result["n_test"]
            or sum(intents[i]["n_correct"] for i in LABELLED_INTENTS) != result["n_correct"]
        ):
            raise PipelineError(path, "intents", "expected per-intent counts that add up to n_test and n_correct")
    return result


def has_intent_counts(cell: Mapping[str, Any]) -> bool:
    """Whether a cell records ``n_test`` and ``n_correct`` per intent (every cell :func:`train_cell` writes)."""
    intents = cell.get("intents")
    return isinstance(intents, Mapping) and all(
        isinstance(intents.get(intent), Mapping) and "n_test" in intents[intent] and "n_correct" in intents[intent]
        for intent in LABELLED_INTENTS
    )


def intent_recall(cell: Mapping[str, Any], intent: str) -> Fraction | None:
    """Share of a cell's ``intent`` test windows it recognised, exactly; None when it has none."""
    counts = cell["intents"][intent]
    return Fraction(counts["n_correct"], counts["n_test"]) if counts["n_test"] else None


def mean_recall(hits_and_totals) -> Fraction:
    """The balanced accuracy, exactly: the mean over intents of hits / windows, over the intents that have
    windows (``(hits, total)`` pairs). Every balanced accuracy of the package is this one."""
    recalls = [Fraction(hits, total) for hits, total in hits_and_totals if total]
    return sum(recalls, Fraction(0)) / len(recalls)


def balanced_accuracy(cell: Mapping[str, Any]) -> Fraction:
    """Mean recall over the intents with test windows, exactly; a cell without per-intent counts: its accuracy.

    Exact, so that equal accuracies from different test-set sizes tie exactly. On the balanced
    test windows a cell is scored on (:func:`train_cell`) this equals ``n_correct / n_test``.
    """
    if not has_intent_counts(cell):
        return Fraction(cell["n_correct"], cell["n_test"])
    counts = cell["intents"]
    return mean_recall((counts[i]["n_correct"], counts[i]["n_test"]) for i in LABELLED_INTENTS)
