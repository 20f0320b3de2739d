"""The selection rule of the model-selection grids (thesis 4.1–4.3): choose cells, install their models.

:func:`select_cells` ranks a method's grid cells (:mod:`pipeline.models.grid`) by balanced accuracy
under one of two rules: the thesis' "best accuracy, fewest states", or one number of states for
every column, as the thesis settled on for 4HMMs ("three state models are used for all").
:func:`run_select` reads the cells of one method, applies the rule and copies the chosen model
files (validated on the way) to the method's model folder with a ``selection.json`` saying what
was chosen from what.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence

from pipeline.core.errors import ConfigError, PipelineError
from pipeline.models.grid import balanced_accuracy, model_file_name, read_cell
from pipeline.models.model_file import canonical_json, read_model, write_bytes_atomic
from pipeline.core.trial import LABELLED_INTENTS

log = logging.getLogger(__name__)

SELECTION_FORMAT = "pipeline.selection/1"
SelectionRule = Literal["best_accuracy_fewest_states", "same_states_best_mean_accuracy"]
SELECTION_RULES: tuple[str, ...] = ("best_accuracy_fewest_states", "same_states_best_mean_accuracy")


def select_cells(
    cells: Sequence[Mapping[str, Any]], *, rule: SelectionRule, per_column: bool, column_order: Sequence[str] | None = None
) -> dict[str | None, Mapping[str, Any]]:
    """Choose cells by the selection rule (pure).

    Parameters
    ----------
    cells : sequence of cell result mappings (``cell.json`` contents), one method
    rule : {"best_accuracy_fewest_states", "same_states_best_mean_accuracy"}
        ``best_accuracy_fewest_states`` — the thesis' rule: highest test accuracy; ties go to
        fewer states, then the shorter window, then the earlier column.
        ``same_states_best_mean_accuracy`` — one number of states for every column (with
        ``per_column``): the highest mean accuracy over the columns, ties to fewer states. This
        is what the thesis did for 4HMMs in the end ("three state models are used for all").
        Both rules keep the thesis' names but rank by
        :func:`pipeline.models.grid.balanced_accuracy` (mean recall over the intents), so a cell
        cannot win by favouring the more frequent intent.
    per_column : bool
        Select one cell per column (4HMMs: one pair per robot mode) instead of one overall.
    column_order : sequence of str, optional
        Column order for tie-breaking; default: order of first appearance.

    Returns
    -------
    dict
        ``{column: cell}`` when ``per_column``, else ``{None: cell}``.
    """
    if rule not in SELECTION_RULES:
        raise ConfigError("select", "rule", f"expected one of {SELECTION_RULES}, got {rule!r}")
    if not cells:
        raise ValueError("cells must not be empty")
    methods = {cell["method"] for cell in cells}
    if len(methods) != 1:
        raise ValueError(f"cells must belong to one method (got {sorted(methods)})")
    order = list(column_order) if column_order is not None else list(dict.fromkeys(cell["column"] for cell in cells))
    seen: set[tuple[str, int]] = set()
    for cell in cells:
        key = (cell["column"], cell["n_states"])
        if key in seen:
            raise ValueError(f"cells must be unique per (column, n_states) (got {key} twice)")
        seen.add(key)

    def rank(cell: Mapping[str, Any]) -> tuple:
        return (-balanced_accuracy(cell), cell["n_states"], cell["window"], order.index(cell["column"]))

    groups: dict[str | None, list[Mapping[str, Any]]] = {}
    for cell in cells:
        groups.setdefault(cell["column"] if per_column else None, []).append(cell)
    if rule == "best_accuracy_fewest_states" or not per_column:
        if rule == "same_states_best_mean_accuracy":
            raise ConfigError("select", "rule", "same_states_best_mean_accuracy needs per_column selection")
        return {
            group: min(members, key=rank)
            for group, members in sorted(groups.items(), key=lambda g: order.index(g[0]) if g[0] is not None else 0)
        }
    states = sorted({cell["n_states"] for cell in cells})
    complete = [s for s in states if all(any(c["n_states"] == s for c in members) for members in groups.values())]
    if not complete:
        raise ValueError("no number of states has a cell in every column")
    mean = {s: sum(balanced_accuracy(c) for c in cells if c["n_states"] == s) / len(groups) for s in complete}
    chosen = min(complete, key=lambda s: (-mean[s], s))
    return {
        group: next(c for c in members if c["n_states"] == chosen)
        for group, members in sorted(groups.items(), key=lambda g: order.index(g[0]))
    }


def run_select(
    cells: Sequence[Path],
    out_dir: Path,
    *,
    rule: SelectionRule = "best_accuracy_fewest_states",
    per_column: bool = False,
) -> Path:
    """Select among a method's grid cells and install the chosen models.

    Parameters
    ----------
    cells : sequence of Path
        ``cell.json`` files of one method (their folders hold the model files).
    out_dir : Path
        The method's model folder (``processed/<dataset>/models/<method>/``). Receives ``<intent>.json``
        for each intent, or ``<column>/<intent>.json`` with ``per_column`` (4HMMs:
        ``rotation/translation.json`` is λ_T_inR), plus ``selection.json``.
    rule, per_column
        See :func:`select_cells`.

    Returns
    -------
    Path
        ``out_dir / "selection.json"`` (written last).
    """
    cell_paths = [Path(path) for path in cells]
    results = [read_cell(path) for path in cell_paths]
    by_identity = {id(result): path for result, path in zip(results, cell_paths)}
    chosen = select_cells(results, rule=rule, per_column=per_column)
    out_dir = Path(out_dir)
    installed: dict[str, Any] = {}
    # Validate every chosen model before installing any, so a bad one leaves nothing half-done.
    pending: list[tuple[Path, bytes]] = []
    for group, cell in chosen.items():
        cell_dir = by_identity[id(cell)].parent
        target_dir = out_dir / group if group is not None else out_dir
        models: dict[str, str] = {}
        for intent in LABELLED_INTENTS:
            source = cell_dir / model_file_name(intent)
            model = read_model(source)  # refuse to install anything that does not validate
            if model.n_states != cell["n_states"] or model.intent != intent or model.window != cell["window"]:
                raise PipelineError(source, "n_states", f"does not match its cell.json ({cell['n_states']} states, {intent})")
            pending.append((target_dir / f"{intent}.json", source.read_bytes()))
            models[intent] = str((target_dir / f"{intent}.json").relative_to(out_dir))
        installed[group if group is not None else "all"] = {
            "column": cell["column"],
            "n_states": cell["n_states"],
            "window": cell["window"],
            "accuracy": cell["accuracy"],
            "balanced_accuracy": float(balanced_accuracy(cell)),
            "models": models,
        }
    selection = {
        "format": SELECTION_FORMAT,
        "method": results[0]["method"],
        "rule": rule,
        "ranked_by": "balanced_accuracy",
        "per_column": per_column,
        "selected": installed,
        "candidates": sorted(
            (
                {
                    "column": r["column"],
                    "n_states": r["n_states"],
                    "window": r["window"],
                    "accuracy": r["accuracy"],
                    "balanced_accuracy": float(balanced_accuracy(r)),
                }
                for r in results
            ),
            key=lambda r: (r["column"], r["n_states"]),
        ),
    }
    for target, data in pending:
        write_bytes_atomic(target, data)
    path = out_dir / "selection.json"
    write_bytes_atomic(path, canonical_json(selection).encode("utf-8"))
    for group, entry in installed.items():
        log.info(
            "%s %s: selected %d states, length %d (balanced accuracy %.4f)",
            selection["method"],
            group,
            entry["n_states"],
            entry["window"],
            entry["balanced_accuracy"],
        )
    return path
