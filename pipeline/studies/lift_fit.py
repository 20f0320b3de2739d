"""The hand's extra lift while the board moves and while it translates (``person.moving_lift_n``,
``translation_lift_n``), fitted through the simulation on its own people so that the simulated windows'
Ty level matches the real train split's. A diagnostic: its values are never fed back into the simulator;
the calibration table (:mod:`pipeline.studies.calibration`) shows the fitted centres."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.core.atomic import write_bytes_atomic
from pipeline.core.config import DatasetConfig, SegmentConfig
from pipeline.io.ingest import resample
from pipeline.io.segment import windows as cut_windows
from pipeline.io.sequences import SequenceSet, read_sequences
from pipeline.sim import fixed_mode, simulate_trial, trial_spec
from pipeline.sim.campaign import campaign_trial_ids
from pipeline.sim.config import SimConfig
from pipeline.studies.calibration import train_windows_by_intent, ty_levels
from pipeline.studies.identify_resim import SIM_DATASET


def lift_fit_subjects(n: int) -> tuple[str, ...]:
    """The fit's own people, cal1 … cal<n>: names no run draws."""
    return tuple(f"cal{k}" for k in range(1, n + 1))


@dataclass(frozen=True)
class LiftFit:
    """person.moving_lift_n and translation_lift_n (range centres) fitted to the real windows' Ty level.

    ``target``: the real train split's median window mean Ty per intent; ``in_use``: the simulation's
    with the values in use; ``per_moving``: its change per newton of moving lift, per intent;
    ``per_translation``: the translation windows' change per newton of translation lift; ``check``: the
    simulation's with the fitted values (each range keeps its width about the fitted centre), None when a
    fitted range would leave the valid one (a lift below 0 N): ``outside`` names those, and the run goes
    on, since the fit is a diagnostic (nothing feeds its values back into the simulation).
    """

    target: dict[str, float]
    in_use: dict[str, float]
    per_moving: dict[str, float]
    per_translation: float
    moving_lift_n: float
    translation_lift_n: float
    check: dict[str, float] | None
    proposed_ranges: dict[str, list[float]]
    outside: list[str]


def simulated_ty_levels(sim_cfg: SimConfig, seed: int, features: tuple[str, ...], window: int) -> dict[str, float]:
    """Median window mean Ty per intent of the rotation- and translation-mode training campaigns, as the
    pipeline ingests and cuts them; per intent as many windows from each mode (the first ones)."""
    dataset, cut = DatasetConfig.from_dict("sim", SIM_DATASET), SegmentConfig(window, features, window)
    means: dict[tuple[str, str], list[float]] = {}
    for mode in ("rotation", "translation"):
        campaign = f"train_{mode}"
        for trial_id in campaign_trial_ids(campaign, sim_cfg):
            trial = simulate_trial(trial_spec(campaign, trial_id, sim_cfg, seed), sim_cfg, seed, fixed_mode(mode))
            level = cut_windows(resample(trial, dataset), cut).group_by(["seq_id", "intent"], maintain_order=True).agg(pl.col("ty").mean())
            for intent in ("rotation", "translation"):
                means.setdefault((intent, mode), []).extend(level.filter(pl.col("intent") == intent)["ty"].to_list())
    out = {}
    for intent in ("rotation", "translation"):
        parts = [means.get((intent, mode), []) for mode in ("rotation", "translation")]
        n = min(len(p) for p in parts)
        if n == 0:
            raise ValueError(f"no simulated {intent} window in one of the training campaigns")
        out[intent] = float(np.median(np.concatenate([p[:n] for p in parts])))
    return out


def _with_lifts(cfg: SimConfig, moving: float, translation: float, widths: tuple[float, float]) -> SimConfig:
    """``cfg`` with the two lifts' ranges centred on ``moving`` and ``translation`` (half widths ``widths``)."""
    return replace(
        cfg,
        person=replace(
            cfg.person,
            moving_lift_n=(moving - widths[0], moving + widths[0]),
            translation_lift_n=(translation - widths[1], translation + widths[1]),
        ),
    )


def fit_lift(sim_cfg: SimConfig, real: SequenceSet, seed: int) -> LiftFit:
    """Fit the two lifts so that the simulated windows' Ty level (:func:`simulated_ty_levels`) matches the
    real train split's (:func:`ty_levels`): the level is nearly linear in both, so three runs give the
    slopes about the values in use (those; a newton more of moving lift; one more of translation lift),
    one step solves for both, and a fourth run checks the solution."""
    if "ty" not in real.features:
        raise ValueError(f"the real windows have no ty feature (features {list(real.features)})")
    target = ty_levels(train_windows_by_intent(real), real.features)
    p = sim_cfg.person
    widths = ((p.moving_lift_n[1] - p.moving_lift_n[0]) / 2, (p.translation_lift_n[1] - p.translation_lift_n[0]) / 2)

    def level(moving: float, translation: float) -> dict[str, float]:
        return simulated_ty_levels(_with_lifts(sim_cfg, moving, translation, widths), seed, real.features, real.window)

    # about the values in use (one Newton step from them: the level is nearly, not exactly, linear)
    m0, t0 = sum(p.moving_lift_n) / 2, sum(p.translation_lift_n) / 2
    at, moving, translating = level(m0, t0), level(m0 + 1.0, t0), level(m0, t0 + 1.0)
    per_moving = {i: moving[i] - at[i] for i in at}
    per_translation = translating["translation"] - at["translation"]
    d_moving = (target["rotation"] - at["rotation"]) / per_moving["rotation"]
    d_translation = (target["translation"] - at["translation"] - per_moving["translation"] * d_moving) / per_translation
    moving_lift, translation_lift = m0 + d_moving, t0 + d_translation
    proposed = {
        "moving_lift_n": [moving_lift - widths[0], moving_lift + widths[0]],
        "translation_lift_n": [translation_lift - widths[1], translation_lift + widths[1]],
    }
    outside = [name for name, (low, _) in proposed.items() if low < 0]  # a lift is an upward force: 0 N or more
    check = None if outside else level(moving_lift, translation_lift)
    return LiftFit(target, at, per_moving, per_translation, moving_lift, translation_lift, check, proposed, outside)


def run_lift_fit(
    sim_cfg: SimConfig, real_sequences: str | Path, seed: int, subjects: Sequence[str], trials_per_intent: int, output: str | Path
) -> LiftFit:
    """The fit on ``subjects`` (their own people, not a run's), ``trials_per_intent`` training trials per
    robot mode and intent; the result as JSON."""
    cfg = replace(sim_cfg, protocol=replace(sim_cfg.protocol, subjects=tuple(subjects), train_trials_per_intent=trials_per_intent))
    fit = fit_lift(cfg, read_sequences(real_sequences), seed)
    document = {
        "what": "person.moving_lift_n and translation_lift_n fitted to the real train split's Ty level",
        "seed": seed,
        "subjects": list(subjects),
        "train_trials_per_intent": trials_per_intent,
        "ranges_in_use": {
            "moving_lift_n": list(sim_cfg.person.moving_lift_n),
            "translation_lift_n": list(sim_cfg.person.translation_lift_n),
        },
        **asdict(fit),
    }
    write_bytes_atomic(Path(output), (json.dumps(document, indent=2, sort_keys=True) + "\n").encode("utf-8"))
    return fit


def lift_fit_summary(fit: LiftFit) -> str:
    """One line of a lift fit: the fitted lifts; the simulated Ty levels with them, or which fitted range
    would leave the valid one; the real train split's levels and the simulation's with the values in use."""
    levels = (
        "not simulated: "
        + ", ".join(
            f"{name} would leave the valid range ({low:.3f}–{high:.3f} N)"
            for name, (low, high) in fit.proposed_ranges.items()
            if name in fit.outside
        )
        if fit.check is None
        else f"Ty level rotation {fit.check['rotation']:+.3f} / translation {fit.check['translation']:+.3f} N·m"
    )
    return (
        f"moving_lift {fit.moving_lift_n:.3f} N, translation_lift {fit.translation_lift_n:.3f} N; {levels} "
        f"(real {fit.target['rotation']:+.3f} / {fit.target['translation']:+.3f}; in use {fit.in_use['rotation']:+.3f} / "
        f"{fit.in_use['translation']:+.3f})"
    )
