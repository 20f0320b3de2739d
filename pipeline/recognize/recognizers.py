"""The four recognizers of the thesis' Table 3 and the selected variant, each with a streaming and a batch face.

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
- ``2HMMs_CV`` (beyond the thesis): a 2-HMM recognizer whose features, covariance,
  states, window and decision rule were chosen by grouped cross-validation on the real kuka2016
  train split (:mod:`pipeline.studies.variants`). Its features may include first differences
  (``d_<axis>``, 0 at a trial's first tick) and the torque magnitude ``norm_ty_tz``; its rule
  may be a threshold or a logistic model on the per-tick log-likelihoods (:class:`LikelihoodRule`).

Before L ticks have been seen, the warm-up policy decides: ``wait`` holds the initial decision
(likelihoods NaN), ``zeros`` scores a window that starts zero-filled, as the 2016 program did.

The streaming faces need numpy only (importing this module does not import polars; the batch
faces import it when called). A 4HMMs ``step`` scores the four models together
(:class:`pipeline.models.scoring.StreamingScorers`): ~30 µs median per tick for four 5-state models
(``tests/benchmarks/bench_streaming.py``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pipeline.core.catalog import METHOD_ORDER, METHODS
from pipeline.core.config import AXES
from pipeline.core.errors import ConfigError, ModelFileError
from pipeline.models.model_file import HmmModel, read_model
from pipeline.models.scoring import StreamingScorers, score_stream

if TYPE_CHECKING:  # the batch faces only: the streaming faces run without polars (a robot)
    import polars as pl

ROTATION, TRANSLATION = "rotation", "translation"
DIFF_PREFIX = "d_"  # d_<axis>: the axis' change since the tick before (0 at a trial's first tick)
TORQUE_NORM = "norm_ty_tz"  # sqrt(ty² + tz²)
RULE_KINDS = ("ll", "threshold", "logistic")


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


@dataclass(frozen=True)
class LikelihoodRule:
    """How a window's two log-likelihoods become a vote; fitted on training windows only.

    ``ll``: rotation iff LL_R > LL_T (the thesis' rule). ``threshold``: rotation iff
    (LL_R − LL_T)/L > ``threshold``. ``logistic``: rotation iff
    Σ coef_i · (v_i − centre_i)/scale_i + intercept > 0 with v = (LL_R/L, LL_T/L).
    """

    kind: str = "ll"
    threshold: float = 0.0
    coef: tuple[float, ...] = ()
    intercept: float = 0.0
    centre: tuple[float, ...] = ()
    scale: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in RULE_KINDS:
            raise ValueError(f"kind must be one of {RULE_KINDS} (got {self.kind!r})")
        values = (self.threshold, self.intercept, *self.coef, *self.centre, *self.scale)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values):
            raise ValueError(f"threshold, coef, intercept, centre and scale must be finite numbers (got {values})")
        if self.kind == "logistic" and not (len(self.coef) == len(self.centre) == len(self.scale) == 2 and all(v > 0 for v in self.scale)):
            raise ValueError("a logistic rule needs two coef, centre and scale values, scale > 0")

    def rotation(self, ll_per_tick: np.ndarray) -> np.ndarray:
        """(n, 2) per-tick log-likelihoods (LL/L) of the rotation and translation model → rotation?"""
        if self.kind == "ll":
            return ll_per_tick[:, 0] > ll_per_tick[:, 1]
        if self.kind == "threshold":
            return ll_per_tick[:, 0] - ll_per_tick[:, 1] > self.threshold
        z = (ll_per_tick - np.asarray(self.centre)) / np.asarray(self.scale)
        return z @ np.asarray(self.coef) + self.intercept > 0

    def vote(self, ll_rotation: float, ll_translation: float, window: int) -> str | None:
        """The same rule on one window's two LLs (None while either is not finite)."""
        if not (math.isfinite(ll_rotation) and math.isfinite(ll_translation)):
            return None
        if self.kind == "ll":
            rotation = ll_rotation > ll_translation
        elif self.kind == "threshold":
            rotation = (ll_rotation - ll_translation) / window > self.threshold
        else:
            v = (ll_rotation / window, ll_translation / window)
            rotation = sum(c * (x - m) / s for c, x, m, s in zip(self.coef, v, self.centre, self.scale)) + self.intercept > 0
        return ROTATION if rotation else TRANSLATION

    def to_json_dict(self) -> dict:
        out: dict = {"kind": self.kind}
        if self.kind == "threshold":
            out["threshold_per_tick"] = self.threshold
        if self.kind == "logistic":
            out.update(coef=list(self.coef), intercept=self.intercept, centre=list(self.centre), scale=list(self.scale))
        return out


LL_RULE = LikelihoodRule()
RULE_FORMAT = "pipeline.likelihood_rule/1"
_RULE_KEYS = {"ll": set(), "threshold": {"threshold_per_tick"}, "logistic": {"coef", "intercept", "centre", "scale"}}


def rule_to_bytes(rule: LikelihoodRule, method: str, window: int) -> bytes:
    body = {"format": RULE_FORMAT, "method": method, "window": int(window), **rule.to_json_dict()}
    return (json.dumps(body, sort_keys=True, indent=1, allow_nan=False) + "\n").encode("utf-8")


def read_rule(path: str | Path, window: int) -> LikelihoodRule:
    """A decision-rule file (plain JSON, validated); ``window`` must match the models' L."""
    path = Path(path)

    def bad(field: str, problem: str) -> ModelFileError:
        return ModelFileError(path, field, problem)

    try:
        body = json.loads(path.read_text(encoding="utf-8"), parse_constant=lambda token: float("nan"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise bad("", f"expected a JSON decision-rule file ({exc.__class__.__name__}: {exc})") from None
    if not isinstance(body, dict):
        raise bad("", f"expected a JSON object, got {type(body).__name__}")
    if body.get("format") != RULE_FORMAT:
        raise bad("format", f"expected {RULE_FORMAT!r}, got {body.get('format')!r}")
    kind = body.get("kind")
    if kind not in _RULE_KEYS:
        raise bad("kind", f"expected one of {list(RULE_KINDS)}, got {kind!r}")
    allowed = {"format", "method", "window", "kind"} | _RULE_KEYS[kind]
    unknown, missing = sorted(set(body) - allowed), sorted(allowed - set(body))
    if unknown or missing:
        raise bad((unknown or missing)[0], "unknown key" if unknown else "missing")
    if body["window"] != window or isinstance(body["window"], bool):
        raise bad("window", f"expected the models' window {window}, got {body['window']!r}")
    try:
        return LikelihoodRule(
            kind,
            threshold=body.get("threshold_per_tick", 0.0),
            coef=tuple(body.get("coef", ())),
            intercept=body.get("intercept", 0.0),
            centre=tuple(body.get("centre", ())),
            scale=tuple(body.get("scale", ())),
        )
    except (TypeError, ValueError) as exc:
        raise bad(kind, str(exc)) from None


def check_features(features: tuple[str, ...]) -> None:
    """Every feature is a wrench axis, ``d_<axis>`` or ``norm_ty_tz``; raise ValueError otherwise."""
    for f in features:
        base = f[len(DIFF_PREFIX) :] if f.startswith(DIFF_PREFIX) else f
        if base not in AXES and f != TORQUE_NORM:
            raise ValueError(f"feature {f!r}: expected one of {list(AXES)}, d_<axis> or {TORQUE_NORM}")


class FeatureStream:
    """Calibrated wrench samples → a model's observation vectors, tick by tick or for a whole trial."""

    def __init__(self, features: tuple[str, ...]):
        check_features(features)
        self.features = tuple(features)
        self._plain = all(f in AXES for f in self.features)
        self._columns = _feature_index(self.features) if self._plain else []
        self.reset()

    def reset(self) -> None:
        self._previous: list[float] | None = None

    def _value(self, name: str, values: list[float], previous: list[float]) -> float:
        if name == TORQUE_NORM:
            return math.hypot(values[AXES.index("ty")], values[AXES.index("tz")])
        if name.startswith(DIFF_PREFIX):
            c = AXES.index(name[len(DIFF_PREFIX) :])
            return values[c] - previous[c]
        return values[AXES.index(name)]

    def push(self, values: list[float]) -> list[float]:
        """One sample as 6 floats [fx fy fz tx ty tz] → the observation vector."""
        if self._plain:
            return [values[c] for c in self._columns]
        previous = values if self._previous is None else self._previous
        self._previous = values
        return [self._value(f, values, previous) for f in self.features]

    def batch(self, wrench: np.ndarray) -> np.ndarray:
        """(n_ticks, 6) samples of one trial → (n_ticks, n_features); the same numbers as :meth:`push`."""
        if self._plain:
            return wrench[:, self._columns]
        previous = np.concatenate([wrench[:1], wrench[:-1]]) if len(wrench) else wrench
        out = []
        for f in self.features:
            if f == TORQUE_NORM:
                out.append(np.hypot(wrench[:, AXES.index("ty")], wrench[:, AXES.index("tz")]))
            elif f.startswith(DIFF_PREFIX):
                c = AXES.index(f[len(DIFF_PREFIX) :])
                out.append(wrench[:, c] - previous[:, c])
            else:
                out.append(wrench[:, AXES.index(f)])
        return np.stack(out, axis=1)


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
    """λ_R against λ_T over the last L ticks (by default the thesis' rule LL_R > LL_T)."""

    def __init__(
        self,
        name: str,
        rotation: HmmModel,
        translation: HmmModel,
        initial: str = ROTATION,
        warmup: str = "wait",
        rule: LikelihoodRule = LL_RULE,
    ):
        if rotation.features != translation.features or rotation.window != translation.window:
            raise ValueError(f"{name}: the two models need the same features and window")
        self.name, self.models, self.initial, self.warmup, self.rule = name, (rotation, translation), initial, warmup, rule
        self._features = FeatureStream(rotation.features)
        self._scorers = StreamingScorers([m.params for m in self.models], rotation.window, warmup)
        self.reset()

    def reset(self) -> None:
        self.state = self.initial
        self._features.reset()
        self._scorers.reset()

    def _decide(self, llr: float, llt: float) -> Decision:
        vote = self.rule.vote(llr, llt, self.models[0].window)
        if vote is not None:
            self.state = vote
        return Decision(self.state, llr, llt)

    def step(self, sample: np.ndarray) -> Decision:
        return self._decide(*self._scorers.push_floats(self._features.push(_sample_values(sample))))

    def batch(self, frames: pl.DataFrame) -> pl.DataFrame:
        self.reset()
        x = self._features.batch(_wrench_matrix(frames))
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
        vote = LL_RULE.vote(llr, llt, 1)  # the thesis' rule: the window length does not enter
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
        streams = {mode: [score_stream(m.params, x, m.window, self.warmup).tolist() for m in pair] for mode, pair in self.pairs.items()}
        decisions = [self._decide({mode: (s[0][t], s[1][t]) for mode, s in streams.items()}) for t in range(len(x))]
        return _table(decisions)


def _table(decisions: list[Decision]) -> pl.DataFrame:
    return _polars().DataFrame(
        {
            "predicted": [d.decided for d in decisions],
            "ll_rotation": np.array([d.ll_rotation for d in decisions], dtype=np.float64),
            "ll_translation": np.array([d.ll_translation for d in decisions], dtype=np.float64),
        }
    )


# --- building a method's recognizer from its model folder (pipeline.core.catalog.Method.build) ---------


def _pair(models_dir: Path) -> tuple[HmmModel, HmmModel]:
    return read_model(models_dir / "rotation.json"), read_model(models_dir / "translation.json")


def _two_hmms(method: str, models_dir: Path, initial: str, warmup: str, switchfunc) -> Recognizer:
    return TwoHMMs(method, *_pair(models_dir), initial, warmup)


def _two_hmms_with_rule(method: str, models_dir: Path, initial: str, warmup: str, switchfunc) -> Recognizer:
    rotation, translation = _pair(models_dir)
    try:
        check_features(rotation.features)
    except ValueError as exc:
        raise ModelFileError(models_dir / "rotation.json", "features", str(exc)) from None
    return TwoHMMs(method, rotation, translation, initial, warmup, read_rule(models_dir / "rule.json", rotation.window))


def _four_hmms(method: str, models_dir: Path, initial: str, warmup: str, switchfunc) -> Recognizer:
    return FourHMMs({mode: _pair(models_dir / mode) for mode in (ROTATION, TRANSLATION)}, initial, warmup)


def _switch_func(method: str, models_dir: Path | None, initial: str, warmup: str, switchfunc) -> Recognizer:
    if switchfunc is None:
        raise ConfigError("recognizer", method, "needs f0 and δ")
    return SwitchFunc(switchfunc, initial)


BUILDERS = {"two_hmms": _two_hmms, "two_hmms_with_rule": _two_hmms_with_rule, "four_hmms": _four_hmms, "switch_func": _switch_func}


def build_recognizer(
    method: str, models_dir: str | Path | None, initial: str = ROTATION, warmup: str = "zeros", switchfunc: SwitchFuncParams | None = None
) -> Recognizer:
    """The recognizer of a registered method (:data:`pipeline.core.catalog.METHODS`) from its model folder
    (``processed/<dataset>/models/<method>``; SwitchFunc takes its parameters instead)."""
    spec = METHODS.get(method)
    if spec is None:
        raise ConfigError("recognizer", "method", f"expected one of {', '.join(METHOD_ORDER)}, got {method!r}")
    if spec.model_files and models_dir is None:
        raise ConfigError("recognizer", method, "needs a models folder")
    return BUILDERS[spec.build](method, Path(models_dir) if models_dir else None, initial, warmup, switchfunc)
