"""The closed loop (DESIGN.md stage 6): a recognizer decides the simulated robot's mode at 25 Hz.

- ``RecognizerHook``: the simulator's hook around a recognizer. It calibrates the raw 25 Hz
  sample exactly as the ingest does (offsets, Ty correction from joint 7, frame), so the
  decisions in the loop equal a batch replay of the ingested trial (checked in the workflow:
  the ``recorded`` column of a closed-loop replay agrees 100 %).
- ``run_closed_loop``: a closed-loop evaluation campaign of one method.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.core.config import AXES, FRAME_SIGNS, DatasetConfig
from pipeline.recognize.factory import RecognizerConfig, recognizers_for
from pipeline.io.ingest import calibrate
from pipeline.recognize.recognizers import Recognizer, SwitchFuncParams


class RecognizerHook:
    """The simulator's hook: raw sample → calibrated as by the ingest → recognizer → robot mode."""

    records_prediction = True

    def __init__(self, recognizer: Recognizer, dataset: DatasetConfig):
        self.recognizer, self.dataset = recognizer, dataset
        self.name = recognizer.name
        self._signs = np.array([FRAME_SIGNS[dataset.frame][a] for a in AXES])
        recognizer.reset()

    def __call__(self, t_s: float, wrench_raw: np.ndarray, mode: str, joint7: float) -> str:
        sample = calibrate(np.asarray(wrench_raw, dtype=np.float64)[None, :], self.dataset.calibration, np.array([joint7]))[0] * self._signs
        return self.recognizer.step(sample).decided


def run_closed_loop(
    campaign: str,
    method: str,
    out_dir: str | Path,
    sim_cfg,
    seed: int,
    dataset: DatasetConfig,
    models_root: str | Path,
    rec_cfg: RecognizerConfig,
    switchfunc: SwitchFuncParams | None,
    trial_ids: list[str] | None = None,
) -> list[Path]:
    """A closed-loop evaluation campaign with ``method`` deciding the robot's mode at 25 Hz.

    Every trial gets a fresh recognizer; the person's draws depend on the trial id only, so all
    methods face the same people.
    """
    from pipeline.sim.campaign import run_campaign

    def hook_factory(trial_id: str):
        (recognizer,) = recognizers_for([method], models_root, rec_cfg, switchfunc)
        return RecognizerHook(recognizer, dataset)

    return run_campaign(campaign, Path(out_dir), sim_cfg, seed, trial_ids, hook_factory=hook_factory, dataset=dataset.name)
