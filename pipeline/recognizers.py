"""The four recognizers of the thesis' Table 3, each with a streaming and a batch face.

Streaming: ``step(sample)`` takes one calibrated 25 Hz wrench sample (``fx fy fz tx ty tz``,
N and N·m) and returns a :class:`Decision`; it runs inside the simulator's loop and could run
on a robot. Batch: ``batch(frames)`` takes one trial's frames and returns every tick's decision
through the batched scorer. Both faces share the decision logic (``_Logic``), so they give the
same decisions on the same stream (tested).

- ``2HMMs_OnlyImp`` / ``2HMMs_RotTra``: rotation when LL(O|λ_R) > LL(O|λ_T) over the last L ticks.
- ``4HMMs``: the current decision picks its pair (λ_R, λ_T trained in that robot mode); when
  that pair votes for the other mode, the *next* window goes to the other mode's pair, and the
  decision changes only if that pair agrees (the switch block, thesis Fig. 26 and section 3.3.2).
- ``SwitchFunc``: F = sqrt(fx² + fy²); rotation while F < f0, translation once F > f0 + δ,
  otherwise the decision holds (Karayiannidis et al. 2014; thesis section 3.4).

Before L ticks have been seen, the warm-up policy decides: ``wait`` holds the initial decision
(likelihoods NaN), ``zeros`` scores a window that starts zero-filled, as the 2016 program did.

The streaming faces need numpy only (importing this module does not import polars; the batch
faces import it when called). A 4HMMs ``step`` scores the four models together
(:class:`pipeline.scoring.StreamingScorers`): ~30 µs median per tick for four 5-state models
(``tests/benchmarks/bench_streaming.py``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .config import AXES
from .model_file import HmmModel
from .scoring import StreamingScorers, score_stream

if TYPE_CHECKING:  # the batch faces only: the streaming faces run without polars (a robot)
    import polars as pl

ROTATION, TRANSLATION = "rotation", "translation"
METHODS = ("2HMMs_OnlyImp", "2HMMs_RotTra", "4HMMs", "SwitchFunc")


@dataclass(frozen=True)
class Decision:
    decided: str
    ll_rotation: float = float("nan")
    ll_translation: float = float("nan")


@dataclass(frozen=True)
class SwitchFuncParams:
    """Threshold f0 and hysteresis δ (N), from the training forces: f0 = μ − σ/2, δ = σ (eqs. 25–26)."""

    f0: float
    delta: float
    mu: float = float("nan")
    sigma: float = float("nan")

    @staticmethod
    def from_forces(fx: np.ndarray, fy: np.ndarray) -> "SwitchFuncParams":
        magnitude = np.hypot(fx, fy)
        mu, sigma = float(np.mean(magnitude)), float(np.std(magnitude, ddof=1))
        return SwitchFuncParams(f0=mu - sigma / 2, delta=sigma, mu=mu, sigma=sigma)


def _two_model_vote(ll_rotation: float, ll_translation: float) -> str | None:
    if not (math.isfinite(ll_rotation) and math.isfinite(ll_translation)):
        return None
    return ROTATION if ll_rotation > ll_translation else TRANSLATION


def _sample_values(sample) -> list[float]:
    values = np.asarray(sample, dtype=np.float64)
    if values.shape != (len(AXES),):
        raise ValueError(f"sample must have shape ({len(AXES)},) [{' '.join(AXES)}] (got {values.shape})")
    return values.tolist()


class Recognizer:
    """Common face of the four methods."""

    name: str

    def reset(self) -> None:
        raise NotImplementedError

    def step(self, sample: np.ndarray) -> Decision:
        """One calibrated sample, shape (6,) [fx fy fz tx ty tz] → the decision from this tick on."""
        raise NotImplementedError

    def batch(self, frames: pl.DataFrame) -> pl.DataFrame:
        """Frames of one trial (tick order) → columns ``predicted, ll_rotation, ll_translation``."""
        raise NotImplementedError


def _wrench_matrix(frames: pl.DataFrame) -> np.ndarray:
    return frames.select(AXES).to_numpy().astype(np.float64)


def _polars():
    import polars

    return polars


def _feature_index(features: tuple[str, ...]) -> list[int]:
    return [AXES.index(f) for f in features]


class SwitchFunc(Recognizer):
    name = "SwitchFunc"

    def __init__(self, params: SwitchFuncParams, initial: str = ROTATION):
        self.params, self.initial = params, initial
        self.reset()

    def reset(self) -> None:
        self.state = self.initial

    def _update(self, magnitude: float) -> str:
        if self.state == ROTATION and magnitude > self.params.f0 + self.params.delta:
            self.state = TRANSLATION
        elif self.state == TRANSLATION and magnitude < self.params.f0:
            self.state = ROTATION
        return self.state

    def step(self, sample: np.ndarray) -> Decision:
        return Decision(self._update(float(np.hypot(sample[0], sample[1]))))

    def batch(self, frames: pl.DataFrame) -> pl.DataFrame:
        self.reset()
        magnitude = np.hypot(frames["fx"].to_numpy(), frames["fy"].to_numpy())
        decided = [self._update(float(f)) for f in magnitude]
        nan = np.full(len(decided), np.nan)
        return _polars().DataFrame({"predicted": decided, "ll_rotation": nan, "ll_translation": nan})


class TwoHMMs(Recognizer):
    """λ_R against λ_T over the last L ticks."""

    def __init__(self, name: str, rotation: HmmModel, translation: HmmModel, initial: str = ROTATION, warmup: str = "wait"):
        if rotation.features != translation.features or rotation.window != translation.window:
            raise ValueError(f"{name}: the two models need the same features and window")
        self.name, self.models, self.initial, self.warmup = name, (rotation, translation), initial, warmup
        self._columns = _feature_index(rotation.features)
        self._scorers = StreamingScorers([m.params for m in self.models], rotation.window, warmup)
        self.reset()

    def reset(self) -> None:
        self.state = self.initial
        self._scorers.reset()

    def _decide(self, llr: float, llt: float) -> Decision:
        vote = _two_model_vote(llr, llt)
        if vote is not None:
            self.state = vote
        return Decision(self.state, llr, llt)

    def step(self, sample: np.ndarray) -> Decision:
        values = _sample_values(sample)
        return self._decide(*self._scorers.push_floats([values[c] for c in self._columns]))

    def batch(self, frames: pl.DataFrame) -> pl.DataFrame:
        self.reset()
        x = _wrench_matrix(frames)[:, self._columns]
        llr, llt = (score_stream(m.params, x, m.window, self.warmup) for m in self.models)
        decisions = [self._decide(a, b) for a, b in zip(llr.tolist(), llt.tolist())]
        return _table(decisions)


class FourHMMs(Recognizer):
    """A pair per robot mode and the switch block (thesis Figs. 25–26)."""

    name = "4HMMs"

    def __init__(self, pairs: Mapping[str, tuple[HmmModel, HmmModel]], initial: str = ROTATION, warmup: str = "wait"):
        if set(pairs) != {ROTATION, TRANSLATION}:
            raise ValueError("4HMMs needs a (λ_R, λ_T) pair for each of the rotation and translation modes")
        models = [m for pair in pairs.values() for m in pair]
        if len({m.features for m in models}) != 1 or len({m.window for m in models}) != 1:
            raise ValueError("4HMMs: all four models need the same features and window")
        self.pairs, self.initial, self.warmup = dict(pairs), initial, warmup
        self._columns = _feature_index(models[0].features)
        # One scorer for the four models (λ_R, λ_T of the rotation pair, then of the translation
        # pair): every model sees every tick, since a pair's window must hold the last L ticks
        # whenever it is consulted.
        self._order = (ROTATION, TRANSLATION)
        self._scorers = StreamingScorers([m.params for mode in self._order for m in self.pairs[mode]], models[0].window, warmup)
        self.reset()

    def reset(self) -> None:
        self.state, self.pending = self.initial, None
        self._scorers.reset()

    def _decide(self, lls: Mapping[str, tuple[float, float]]) -> Decision:
        # Each tick consults one pair: the current mode's, or the other mode's when it is pending.
        return self._update(*lls[self.pending or self.state])

    def _update(self, llr: float, llt: float) -> Decision:
        vote = _two_model_vote(llr, llt)
        if self.pending is None:
            if vote is not None and vote != self.state:
                self.pending = vote
        else:
            if vote == self.pending:
                self.state = self.pending
            self.pending = None
        return Decision(self.state, llr, llt)

    def step(self, sample: np.ndarray) -> Decision:
        values = _sample_values(sample)
        lls = self._scorers.push_floats([values[c] for c in self._columns])
        if (self.pending or self.state) == ROTATION:
            return self._update(lls[0], lls[1])
        return self._update(lls[2], lls[3])

    def batch(self, frames: pl.DataFrame) -> pl.DataFrame:
        self.reset()
        x = _wrench_matrix(frames)[:, self._columns]
        streams = {mode: [score_stream(m.params, x, m.window, self.warmup).tolist() for m in pair]
                   for mode, pair in self.pairs.items()}
        decisions = [self._decide({mode: (s[0][t], s[1][t]) for mode, s in streams.items()}) for t in range(len(x))]
        return _table(decisions)


def _table(decisions: list[Decision]) -> pl.DataFrame:
    return _polars().DataFrame({
        "predicted": [d.decided for d in decisions],
        "ll_rotation": np.array([d.ll_rotation for d in decisions], dtype=np.float64),
        "ll_translation": np.array([d.ll_translation for d in decisions], dtype=np.float64),
    })
