"""The cross-subject campaign: several simulated people, each with training trials.

The default study simulates one person (``sim.protocol.subjects``, as in the thesis). This
campaign simulates ``crosssubject.subjects`` of them, ``s01`` … ``sNN``, each drawn from
:class:`~pipeline.sim.config.PersonConfig`'s ranges by the config seed and the subject id
(:func:`pipeline.sim.person.draw_subject`; so ``s01`` is the default study's person), each
with the thesis' training trials in the three robot modes (``train_impedance``,
``train_rotation``, ``train_translation``). It reuses the campaign code as it is:
:func:`pipeline.sim.campaign.trial_spec` plans each trial with the protocol's subject list and
trial counts replaced, :func:`pipeline.sim.campaign.simulate_trial` runs it. Trial ids are
``<subject>_<campaign>_<k>``. :mod:`pipeline.studies.crosssubject` evaluates the result.

Importing this module does not import MuJoCo (the workflow reads the subject ids at start).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pipeline.core.errors import ConfigError
from pipeline.sim.config import SimConfig
from pipeline.core.catalog import TRAINING_CAMPAIGNS as CATALOG_TRAINING_CAMPAIGNS

if TYPE_CHECKING:
    from pipeline.sim.campaign import TrialSpec

log = logging.getLogger(__name__)

# The thesis' training conditions (section 3.3): the robot held in each mode.
TRAINING_CAMPAIGNS: tuple[str, ...] = CATALOG_TRAINING_CAMPAIGNS


# --- configuration ----------------------------------------------------------------------------


@dataclass(frozen=True)
class CrossSubjectConfig:
    """``crosssubject:`` of the config.

    Attributes
    ----------
    subjects : int
        Number of simulated subjects, ``s01`` … (at least 2).
    trials_per_intent : int
        Per subject and training condition: trials of each intent (at least 2, so the segment
        stage's split leaves each subject a train and a test trial per condition and intent).
    attempts_per_trial : int
        Movements per trial, alternating directions (the default study's campaigns have 6).
    """

    subjects: int = 8
    trials_per_intent: int = 3
    attempts_per_trial: int = 4

    def __post_init__(self) -> None:
        for name, low in (("subjects", 2), ("trials_per_intent", 2), ("attempts_per_trial", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ConfigError("config", f"crosssubject.{name}", f"expected an integer >= {low}, got {value!r}")
        if self.subjects > 99:
            raise ConfigError("config", "crosssubject.subjects", f"expected at most 99 subjects, got {self.subjects}")

    @staticmethod
    def from_dict(d: Mapping) -> "CrossSubjectConfig":
        unknown = sorted(set(d) - {"subjects", "trials_per_intent", "attempts_per_trial"})
        if unknown:
            raise ConfigError(
                "config", f"crosssubject.{unknown[0]}", "unknown key (expected subjects, trials_per_intent, attempts_per_trial)"
            )
        return CrossSubjectConfig(**dict(d))

    @property
    def subject_ids(self) -> tuple[str, ...]:
        return subject_ids(self.subjects)


def subject_ids(n: int) -> tuple[str, ...]:
    """``("s01", …, "sNN")``: ``s01`` is also the default study's (thesis') subject."""
    return tuple(f"s{i:02d}" for i in range(1, int(n) + 1))


# --- simulating a subject -----------------------------------------------------------------------


def subject_sim_config(sim: SimConfig, subject: str, cfg: CrossSubjectConfig) -> SimConfig:
    """The simulator's config with ``subject`` as the protocol's only person and this campaign's trial counts."""
    protocol = replace(
        sim.protocol, subjects=(subject,), train_trials_per_intent=cfg.trials_per_intent, train_attempts_per_trial=cfg.attempts_per_trial
    )
    return replace(sim, protocol=protocol)


def plan_seed(seed: int, subject: str) -> int:
    """Seed of a subject's trial plans (intended speeds, pauses, data-collection patience).

    :func:`pipeline.sim.campaign.trial_spec` draws a plan from the seed and the campaign's trial
    id (``train_rotation_03``), which every subject shares; drawn from the config seed and the
    subject id instead, subjects do not all get the same plans.
    """
    from pipeline.sim.person import seed_sequence

    return int(seed_sequence(seed, f"crosssubject-plan:{subject}").generate_state(1, dtype=np.uint32)[0])


def subject_trial_ids(subject: str, cfg: CrossSubjectConfig) -> list[str]:
    """``<subject>_<campaign>_<k>`` for the three training campaigns, ``2 · trials_per_intent`` each."""
    return [f"{subject}_{campaign}_{k:02d}" for campaign in TRAINING_CAMPAIGNS for k in range(2 * cfg.trials_per_intent)]


def subject_trial_specs(subject: str, sim: SimConfig, seed: int, cfg: CrossSubjectConfig) -> list[TrialSpec]:
    """The subject's planned trials (:class:`pipeline.sim.campaign.TrialSpec`), in :func:`subject_trial_ids` order.

    Each is the campaign's own plan (even k rotation, odd k translation, alternating
    directions), drawn with :func:`plan_seed`, under the subject's trial id.
    """
    from pipeline.sim.campaign import trial_spec

    subject_cfg = subject_sim_config(sim, subject, cfg)
    specs = []
    for campaign in TRAINING_CAMPAIGNS:
        for k in range(2 * cfg.trials_per_intent):
            spec = trial_spec(campaign, f"{campaign}_{k:02d}", subject_cfg, plan_seed(seed, subject))
            specs.append(replace(spec, trial_id=f"{subject}_{campaign}_{k:02d}"))
    return specs


def run_subject(subject: str, out_dir: str | Path, sim: SimConfig, seed: int, cfg: CrossSubjectConfig) -> list[Path]:
    """Simulate one subject's training trials into ``out_dir/<trial_id>.mcap`` (each written atomically).

    The person is :func:`pipeline.sim.person.draw_subject` of ``subject`` under the config
    ``seed`` (as in the default study); each trial's noise comes from the seed and its trial id.
    """
    from pipeline.io.mcap_writer import write_trial
    from pipeline.sim.campaign import simulate_trial
    from pipeline.sim.scene import build_scene

    if subject not in cfg.subject_ids:
        raise ConfigError("command line", "--subject", f"expected one of {list(cfg.subject_ids)}, got {subject!r}")
    subject_cfg = subject_sim_config(sim, subject, cfg)
    scene = build_scene(subject_cfg)
    specs = subject_trial_specs(subject, sim, seed, cfg)
    paths = []
    for i, spec in enumerate(specs, 1):
        trial = simulate_trial(spec, subject_cfg, seed, None, scene)
        path = Path(out_dir) / f"{spec.trial_id}.mcap"
        write_trial(path, trial)
        paths.append(path)
        log.info(
            "%s: %d/%d %s (%.1f s simulated, %s)",
            subject,
            i,
            len(specs),
            spec.trial_id,
            len(trial.wrench) / subject_cfg.robot.control_hz,
            trial.metadata["end_reason"],
        )
    return paths
