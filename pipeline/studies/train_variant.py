"""The fifth method, 2HMMs_CV: the variant that select-variants chose, trained as a recognizer.

:mod:`pipeline.studies.variants` selects a variant of the 2HMMs family by grouped cross-validation on
the real kuka2016 train split; :func:`run_train_variant` reads that selection, fits the variant on
the train split of a dataset's rotation- and translation-mode windows (with the training settings
the variants were selected with, :data:`~pipeline.studies.variant_family.VARIANT_TRAINING`) and
writes it as a recognizer's model folder: one model file per intent (the standardisation folded
into the models, so they read raw features), the decision rule, and a summary. Its test split is
decided once, after the fit, for the summary's ``test_accuracy``. The recognizer itself is
:mod:`pipeline.recognize.recognizers`' (``2HMMs_CV``, beyond the thesis).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.core.trial import LABELLED_INTENTS
from pipeline.core.atomic import write_bytes_atomic
from pipeline.core.catalog import CV_METHOD  # the fifth method: the 2-HMM recognizer chosen by cross-validation on real windows
from pipeline.core.errors import PipelineError
from pipeline.io.sequences import SequenceSet, read_sequences
from pipeline.models.hmm import HmmTrainingConfig
from pipeline.models.model_file import HmmModel, HmmParams, json_sha256, write_model
from pipeline.models.scoring import score_sequences
from pipeline.models.variant_file import CV_FORMAT
from pipeline.recognize.recognizers import LikelihoodRule
from pipeline.studies.variant_family import (
    COVARIANCES,
    DECISIONS,
    FEATURE_SETS,
    RAW_FEATURES,
    VARIANT_TRAINING,
    HmmKey,
    Scaler,
    Variant,
    balanced_accuracy_of_decisions,
    fit_decision,
    fit_pair,
)
from pipeline.studies.variants import VARIANTS_FORMAT

log = logging.getLogger(__name__)

# The 2HMMs_RotTra family: trained on the rotation- and translation-mode windows (kuka2016: pooled files).
CV_CONDITIONS = ("rotation", "translation", "rottra")


def selected_variant(document: Any, source: str | Path) -> Variant:
    """The variant a ``select-variants`` document selected, checked against its own grid."""

    def bad(field: str, problem: str) -> PipelineError:
        return PipelineError(source, field, problem)

    if not isinstance(document, dict) or document.get("format") != VARIANTS_FORMAT:
        raise bad("format", f"expected a select-variants document ({VARIANTS_FORMAT!r})")
    rows = [r for r in document.get("variants", []) if isinstance(r, dict) and r.get("selected") is True]
    if len(rows) != 1:
        raise bad("variants", f"expected exactly one selected variant, got {len(rows)}")
    row = rows[0]
    try:
        variant = Variant(
            HmmKey(str(row["features"]), str(row["covariance"]), int(row["states"]), int(row["window"])), str(row["decision"])
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise bad("variants", f"expected features, covariance, states, window, decision of the selected row ({exc})") from None
    checks = (
        ("features", variant.hmm.features in FEATURE_SETS),
        ("covariance", variant.hmm.covariance in COVARIANCES),
        ("decision", variant.decision in DECISIONS),
        ("states", variant.hmm.states >= 1),
        ("window", variant.hmm.window >= 2),
        ("variant", row.get("variant") == variant.name),
    )
    for field, ok in checks:
        if not ok:
            raise bad(f"selected.{field}", f"expected a valid value, got {row.get(field)!r}")
    return variant


def fold_standardisation(params: HmmParams, scaler: Scaler) -> HmmParams:
    """The same HMM on unstandardised features (x = mean + sd · z): each window's LL then differs
    from the standardised one by −L · Σ log sd, the same for both intents' models."""
    sd, mean = np.asarray(scaler.sd), np.asarray(scaler.mean)
    covars = np.asarray(params.covars) * sd[None, :, None] * sd[None, None, :]
    covars = (covars + covars.transpose(0, 2, 1)) / 2
    return HmmParams(params.startprob, params.transmat, mean + np.asarray(params.means) * sd, covars)


def unstandardised_rule(rule: LikelihoodRule, scaler: Scaler) -> LikelihoodRule:
    """The rule on the folded models' per-tick LLs (LL/L shifts by −Σ log sd; differences do not)."""
    if rule.kind != "logistic":
        return rule
    shift = float(np.sum(np.log(scaler.sd)))
    return replace(rule, centre=tuple(c - shift for c in rule.centre))


@dataclass(frozen=True, eq=False)
class TrainedVariant:
    variant: Variant
    models: Mapping[str, HmmModel]
    rule: LikelihoodRule
    conditions: tuple[str, ...]
    windows: Mapping[str, Mapping[str, int]]
    test_accuracy: float | None

    def decide(self, raw: np.ndarray) -> np.ndarray:
        """(n, L_raw, 3) raw windows → rotation?, as the recognizer decides them (folded models, raw features)."""
        x = FEATURE_SETS[self.variant.hmm.features].windows(raw, self.variant.hmm.window)
        ll = np.stack([score_sequences(self.models[i].params, x) for i in LABELLED_INTENTS], axis=1) / self.variant.hmm.window
        return self.rule.rotation(ll)


def train_selected(variant: Variant, data: SequenceSet, config: HmmTrainingConfig, seed: int) -> TrainedVariant:
    """Fit ``variant`` on the train split of ``data``'s rotation/translation-mode windows; decide its test split once."""
    if data.features != RAW_FEATURES:
        raise PipelineError(data.source, "metadata.features", f"expected {list(RAW_FEATURES)}, got {list(data.features)}")
    present = set(data.frame["condition"].unique().to_list())
    conditions = tuple(c for c in CV_CONDITIONS if c in present)
    split = data.frame["split"].to_numpy()
    intents = data.frame["intent"].to_numpy()
    in_family = data.frame["condition"].is_in(list(conditions)).to_numpy()
    counts = {s: {i: int(np.sum(in_family & (split == s) & (intents == i))) for i in LABELLED_INTENTS} for s in ("train", "test")}
    if min(counts["train"].values()) < 1:
        raise PipelineError(
            data.source, "condition", f"expected train windows of both intents in conditions {list(CV_CONDITIONS)}, got {counts['train']}"
        )
    train = in_family & (split == "train")
    pair = fit_pair(variant.hmm, data.arrays[train], intents[train], config, label=CV_METHOD)
    rule_z = fit_decision(variant.decision, pair.log_likelihoods(data.arrays[train]), intents[train], seed)
    fs = FEATURE_SETS[variant.hmm.features]
    standardisation = {
        "feature_set": fs.name,
        "features": list(fs.names),
        "mean": list(pair.scaler.mean),
        "sd": list(pair.scaler.sd),
        "note": "models trained on z = (x - mean) / sd, stored for x",
    }
    models = {}
    for intent in LABELLED_INTENTS:
        record = pair.records[intent]
        settings = {**record.config, "variant": variant.name, "standardisation": standardisation}
        models[intent] = HmmModel(
            fold_standardisation(pair.models[intent], pair.scaler),
            fs.names,
            variant.hmm.window,
            intent,
            conditions,
            CV_METHOD,
            replace(record, config=settings, config_sha256=json_sha256(settings)),
        )
    trained = TrainedVariant(variant, models, unstandardised_rule(rule_z, pair.scaler), conditions, counts, None)
    test = in_family & (split == "test")
    if min(counts["test"].values()) < 1:
        return trained
    accuracy = balanced_accuracy_of_decisions(intents[test], trained.decide(data.arrays[test]))
    return replace(trained, test_accuracy=float(accuracy))


def run_train_variant(variants_path: str | Path, sequences: str | Path, out_dir: str | Path, config: HmmTrainingConfig) -> dict:
    """The selected variant of ``variants_path`` trained on ``sequences``: model files, rule and summary in ``out_dir``."""
    from pipeline.recognize.recognizers import rule_to_bytes

    variants_path = Path(variants_path)
    try:
        document = json.loads(variants_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise PipelineError(variants_path, "", f"expected a select-variants JSON document ({exc})") from None
    variant = selected_variant(document, variants_path)
    data = read_sequences(sequences)
    config = replace(config, **VARIANT_TRAINING)  # as the variants were trained when selected
    trained = train_selected(variant, data, config, config.seed)
    out = Path(out_dir)
    for intent, model in trained.models.items():
        write_model(model, out / f"{intent}.json")
    write_bytes_atomic(out / "rule.json", rule_to_bytes(trained.rule, CV_METHOD, variant.hmm.window))
    summary = {
        "format": CV_FORMAT,
        "method": CV_METHOD,
        "variant": variant.name,
        "features": list(FEATURE_SETS[variant.hmm.features].names),
        "covariance": variant.hmm.covariance,
        "states": variant.hmm.states,
        "window": variant.hmm.window,
        "decision": variant.decision,
        "selected_on": {
            "file": variants_path.as_posix(),
            "source": document.get("source"),
            "cv_accuracy": document["selected"]["cv_accuracy"],
            "test_accuracy": document["selected"]["test_accuracy"],
        },
        "trained_on": {
            "file": Path(sequences).as_posix(),
            "conditions": list(trained.conditions),
            "split": "train",
            "windows": trained.windows,
        },
        "test_accuracy": trained.test_accuracy,
        "rule": trained.rule.to_json_dict(),
        "config": config.to_json_dict(),
        "files": {"rotation": "rotation.json", "translation": "translation.json", "rule": "rule.json"},
    }
    write_bytes_atomic(out / "selection.json", (json.dumps(summary, indent=1, sort_keys=True) + "\n").encode("utf-8"))
    log.info(
        "%s: %s trained on %s (%s); test split accuracy %s",
        CV_METHOD,
        variant.name,
        sequences,
        ", ".join(trained.conditions),
        "–" if trained.test_accuracy is None else f"{100 * trained.test_accuracy:.1f} %",
    )
    return summary
