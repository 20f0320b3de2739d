"""Shared fixtures: one seed for random tests (printed on failure), the kuka2016 folder, trial builders."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.core.trial import LabelSeries, PoseSeries, TrialData, WrenchSeries

ROOT = Path(__file__).resolve().parents[1]
KUKA2016 = ROOT.parent / "shared" / "data" / "kuka2016"


@pytest.fixture
def seed(request) -> int:
    value = int(os.environ.get("TEST_SEED", "20160701"))
    request.node.user_properties.append(("seed", value))
    print(f"test seed: {value} (set TEST_SEED to change)")
    return value


@pytest.fixture
def rng(seed) -> np.random.Generator:
    return np.random.default_rng(seed)


@pytest.fixture
def kuka2016_dir() -> Path:
    if not KUKA2016.is_dir():
        pytest.skip(f"real 2016 recordings not found at {KUKA2016} (a clone without ../shared)")
    return KUKA2016


def copy_project(work: Path) -> Path:
    """A new project folder holding a copy of this project's Snakefile and workflow/."""
    work.mkdir(parents=True)
    shutil.copy(ROOT / "Snakefile", work)
    shutil.copytree(ROOT / "workflow", work / "workflow")
    return work


SMALL_SEEDS = (2016, 7, 11)  # the default seed first


@pytest.fixture(scope="session")
def small_study_at_three_seeds(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """``pipeline seeds`` on tests/config_small.yaml at :data:`SMALL_SEEDS`, each seed's whole study in
    ``<project>/runs/seed_<N>/`` (with the real kuka2016 data where it is present, so that identify,
    the lift fit, the validation and the findings on the real windows run too). Shared by the
    three-seed test and the byte-identical rerun, which compares its own run with seed 2016's."""
    work = copy_project(tmp_path_factory.mktemp("seeds") / "project")
    small = yaml.safe_load((ROOT / "tests" / "config_small.yaml").read_text())
    if KUKA2016.is_dir():
        small["datasets"] = {"kuka2016": {"path": str(KUKA2016)}}
    (work / "small.yaml").write_text(yaml.safe_dump(small))
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline",
            "seeds",
            "--seeds",
            *map(str, SMALL_SEEDS),
            "--out-dir",
            "runs",
            "--cores",
            "2",
            "--configfile",
            "small.yaml",
            "--project",
            ".",
        ],
        cwd=work,
        capture_output=True,
        text=True,
    )
    return work, result


def make_trial(
    t_ns, force=None, torque=None, trial_id="t001", intents=(("rest", 0),), modes=(("impedance", 0),), metadata=None, predicted=None
) -> TrialData:
    """A trial with the given wrench sample times; labels as (value, t_ns) pairs."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    n = len(t_ns)
    force = np.zeros((n, 3)) if force is None else np.asarray(force, dtype=float)
    torque = np.zeros((n, 3)) if torque is None else np.asarray(torque, dtype=float)
    meta = {
        "dataset": "test",
        "trial_id": trial_id,
        "task": "ROTATION",
        "condition": "impedance",
        "subject": "s1",
        "hand": "right",
        "direction": "forward",
        "speed": "self_selected",
        "seed": "1",
        "config_hash": "0",
        "software_version": "test",
        **(metadata or {}),
    }

    def labels(pairs):
        return LabelSeries(np.array([t for _, t in pairs], dtype=np.int64), tuple(v for v, _ in pairs))

    return TrialData(
        metadata=meta,
        wrench=WrenchSeries(t_ns, force, torque),
        pose=PoseSeries.planar(t_ns, np.linspace(0, 1, n), np.zeros(n), np.zeros(n)),
        mode=labels(modes),
        intent=labels(intents),
        predicted=predicted or {},
    )


# --- simulated hands for the testbed's tests (tests/sim, tests/studies) -------------------------


def sensor_for(cfg, seed: int = 0):
    """The testbed's sensor model of ``cfg`` with its own generator, at the control rate."""
    from pipeline.sim.sensor import SensorModel

    return SensorModel(cfg.sensor, np.random.default_rng(seed), 1.0 / cfg.robot.control_hz)


class Hold:
    """A hand that only lifts (N, upwards) at H."""

    finished = False

    def __init__(self, lift: float):
        self.lift = lift

    def initial_lift(self) -> float:
        return self.lift

    def step(self, x, y, yaw, vx, vy, wz):
        return (0.0, 0.0, self.lift), 0.0, "rest"


class LateralPush(Hold):
    """A constant push (N) at H along the board's lateral axis (flange y), after ``start_s``."""

    def __init__(self, push: float, lift: float = 0.0, start_s: float = 0.2, dt: float = 0.01):
        super().__init__(lift)
        self.push, self.start_s, self.dt, self.t = push, start_s, dt, 0.0

    def step(self, x, y, yaw, vx, vy, wz):
        self.t += self.dt
        f = self.push if self.t >= self.start_s else 0.0
        return (-math.sin(yaw) * f, math.cos(yaw) * f, self.lift), 0.0, "rest"
