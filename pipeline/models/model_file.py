"""Gaussian-HMM parameters and their plain-JSON model files (DESIGN.md stage 5; never pickle).

This is the lowest layer of the HMM code: ``HmmParams`` (validated numbers) and ``HmmModel``
(parameters plus provenance), and the writer and validating reader of model files. The scorer
(:mod:`pipeline.models.scoring`) and the trainer (:mod:`pipeline.models.hmm`) build on it; it does not import
hmmlearn, so a robot-side scorer can load models without it.

File format ``pipeline.hmm/1`` (UTF-8 JSON, keys sorted, floats written with ``repr`` so they
round-trip exactly, one trailing newline)::

    {"format": "pipeline.hmm/1", "kind": "GaussianHMM", "covariance_type": "full",
     "method": "2HMMs_RotTra", "intent": "rotation", "conditions": ["rotation", "translation"],
     "features": ["ty", "tz", "fx"], "window": 25, "n_states": 3,
     "startprob": [S], "transmat": [S][S], "means": [S][F], "covars": [S][F][F],
     "training": {...}, "library_versions": {...}}

Units of ``means`` and ``covars`` are those of the features (N·m for torques, N for forces;
covariances in the products of those units).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from pipeline.core.atomic import write_bytes_atomic
from pipeline.core.errors import ModelFileError
from pipeline.core.trial import LABELLED_INTENTS

FORMAT = "pipeline.hmm/1"

# Row sums of stochastic vectors may be off by rounding only; anything beyond is a broken file.
STOCHASTIC_TOL = 1e-6
# Full covariances from hmmlearn's M-step are symmetric up to rounding; we store them symmetrised.
SYMMETRY_RTOL = 1e-9

_TOP_KEYS = frozenset(
    {
        "format",
        "kind",
        "covariance_type",
        "method",
        "intent",
        "conditions",
        "features",
        "window",
        "n_states",
        "startprob",
        "transmat",
        "means",
        "covars",
        "training",
        "library_versions",
    }
)
_TRAINING_KEYS = frozenset(
    {
        "data_sha256",
        "n_sequences",
        "log_likelihood",
        "restart",
        "n_iter",
        "converged",
        "floor_events",
        "config",
        "config_sha256",
    }
)


def _only_numbers(value: Any) -> bool:
    if isinstance(value, list):
        return all(_only_numbers(item) for item in value)
    # numpy would silently turn "1" or True into 1.0: a model file must hold real numbers.
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _float_array(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    if isinstance(value, list) and not _only_numbers(value):
        raise ValueError(f"{name} must hold only numbers (got strings, booleans or nulls)")
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of numbers (got {type(value).__name__}: {exc})") from None
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape} (got {array.shape})")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite (got {array[~np.isfinite(array)][:3].tolist()})")
    return array


def _check_distribution(name: str, array: np.ndarray) -> None:
    if np.any(array < 0) or np.any(array > 1):
        raise ValueError(f"{name} entries must lie in [0, 1] (got min {array.min()!r}, max {array.max()!r})")
    sums = array.sum(axis=-1)
    bad = np.abs(sums - 1.0) > STOCHASTIC_TOL
    if np.any(bad):
        what = f"{name} rows must sum to 1" if array.ndim == 2 else f"{name} must sum to 1"
        raise ValueError(f"{what} within {STOCHASTIC_TOL} (got {np.atleast_1d(sums)[np.atleast_1d(bad)].tolist()})")


@dataclass(frozen=True, eq=False)
class HmmParams:
    """Parameters of a Gaussian HMM with full covariances.

    Attributes
    ----------
    startprob : ndarray, shape (n_states,)
        Initial state distribution π.
    transmat : ndarray, shape (n_states, n_states)
        Transition matrix A, row-stochastic (``transmat[i, j] = P(j | i)``).
    means : ndarray, shape (n_states, n_features)
        Emission means, in feature units.
    covars : ndarray, shape (n_states, n_features, n_features)
        Emission covariances, symmetric positive definite, in products of feature units.

    Construction validates shapes, finiteness, stochastic rows, symmetry and positive
    definiteness (Cholesky) and raises ``ValueError`` naming the attribute otherwise. Arrays are
    copied and made read-only.
    """

    startprob: np.ndarray
    transmat: np.ndarray
    means: np.ndarray
    covars: np.ndarray

    def __post_init__(self) -> None:
        means = np.asarray(self.means, dtype=np.float64)
        if means.ndim != 2 or means.shape[0] < 1 or means.shape[1] < 1:
            raise ValueError(f"means must have shape (n_states, n_features) (got {means.shape})")
        n_states, n_features = means.shape
        startprob = _float_array("startprob", self.startprob, (n_states,))
        transmat = _float_array("transmat", self.transmat, (n_states, n_states))
        means = _float_array("means", means, (n_states, n_features))
        covars = _float_array("covars", self.covars, (n_states, n_features, n_features))
        _check_distribution("startprob", startprob)
        _check_distribution("transmat", transmat)
        for state, cov in enumerate(covars):
            scale = max(float(np.max(np.abs(cov))), np.finfo(float).tiny)
            asym = float(np.max(np.abs(cov - cov.T)))
            if asym > SYMMETRY_RTOL * scale:
                raise ValueError(f"covars[{state}] must be symmetric (got max |C - C.T| = {asym!r})")
            try:
                np.linalg.cholesky(cov)
            except np.linalg.LinAlgError:
                eig = np.linalg.eigvalsh(cov)
                raise ValueError(f"covars[{state}] must be positive definite (Cholesky failed; eigenvalues {eig.tolist()})") from None
        for name, array in (("startprob", startprob), ("transmat", transmat), ("means", means), ("covars", covars)):
            array = array.copy()
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def n_states(self) -> int:
        return int(self.means.shape[0])

    @property
    def n_features(self) -> int:
        return int(self.means.shape[1])

    def to_json_dict(self) -> dict[str, Any]:
        return {
            "startprob": self.startprob.tolist(),
            "transmat": self.transmat.tolist(),
            "means": self.means.tolist(),
            "covars": self.covars.tolist(),
        }


@dataclass(frozen=True, eq=False)
class TrainingRecord:
    """How a model was trained; all of it is written to the model file.

    ``data_sha256`` is :func:`array_sha256` of the training sequences, ``config`` the training
    configuration as a JSON mapping and ``config_sha256`` :func:`json_sha256` of it.
    ``floor_events`` lists every time the covariance floor had to act (empty when it did not).
    """

    data_sha256: str
    n_sequences: int
    log_likelihood: float
    restart: int
    n_iter: int
    converged: bool
    config: Mapping[str, Any]
    config_sha256: str
    floor_events: tuple[str, ...] = ()

    def to_json_dict(self) -> dict[str, Any]:
        return {
            "data_sha256": self.data_sha256,
            "n_sequences": self.n_sequences,
            "log_likelihood": self.log_likelihood,
            "restart": self.restart,
            "n_iter": self.n_iter,
            "converged": self.converged,
            "floor_events": list(self.floor_events),
            "config": dict(self.config),
            "config_sha256": self.config_sha256,
        }


@dataclass(frozen=True, eq=False)
class HmmModel:
    """One trained intent model: parameters plus what is needed to use and audit it.

    Attributes
    ----------
    params : HmmParams
    features : tuple of str
        Feature names in the column order of ``params.means`` (e.g. ``("ty", "tz", "fx")``).
    window : int
        Sequence (window) length L in 40 ms ticks.
    intent : str
        ``"rotation"`` or ``"translation"``.
    conditions : tuple of str
        Robot modes the training data was recorded in (``("impedance",)``, ``("rotation",
        "translation")``, ``("rottra",)`` for the pooled kuka2016 files, ...).
    method : str
        Recognizer the model belongs to (``"2HMMs_OnlyImp"``, ``"2HMMs_RotTra"``, ``"4HMMs"``).
    training : TrainingRecord
    library_versions : mapping of str to str
    """

    params: HmmParams
    features: tuple[str, ...]
    window: int
    intent: str
    conditions: tuple[str, ...]
    method: str
    training: TrainingRecord
    library_versions: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.features) != self.params.n_features or len(set(self.features)) != len(self.features):
            raise ValueError(f"features must be {self.params.n_features} distinct names (got {list(self.features)})")
        if not all(isinstance(name, str) and name for name in self.features):
            raise ValueError(f"features must be non-empty strings (got {list(self.features)})")
        if isinstance(self.window, bool) or not isinstance(self.window, int) or self.window < 1:
            raise ValueError(f"window must be a positive integer (got {self.window!r})")
        if self.intent not in LABELLED_INTENTS:
            raise ValueError(f"intent must be one of {LABELLED_INTENTS} (got {self.intent!r})")
        if not self.conditions or not all(isinstance(c, str) and c for c in self.conditions):
            raise ValueError(f"conditions must be a non-empty list of names (got {list(self.conditions)})")
        if not isinstance(self.method, str) or not self.method:
            raise ValueError(f"method must be a non-empty string (got {self.method!r})")

    @property
    def n_states(self) -> int:
        return self.params.n_states

    def to_json_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "kind": "GaussianHMM",
            "covariance_type": "full",
            "method": self.method,
            "intent": self.intent,
            "conditions": list(self.conditions),
            "features": list(self.features),
            "window": self.window,
            "n_states": self.n_states,
            **self.params.to_json_dict(),
            "training": self.training.to_json_dict(),
            "library_versions": dict(self.library_versions),
        }


# --- hashing and deterministic JSON -------------------------------------------------------


def canonical_json(value: Any) -> str:
    """Deterministic JSON text: sorted keys, floats via ``repr`` (exact round trip), no NaN.

    Same value → same bytes, on every run and machine with the same Python.
    """
    return json.dumps(value, sort_keys=True, indent=1, ensure_ascii=False, allow_nan=False) + "\n"


def json_sha256(value: Any) -> str:
    """SHA-256 (hex) of the compact canonical JSON of ``value``; used for config hashes."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def array_sha256(array: np.ndarray) -> str:
    """SHA-256 (hex) of an array's shape and its float64 little-endian bytes (C order)."""
    data = np.ascontiguousarray(array, dtype="<f8")
    digest = hashlib.sha256(repr(tuple(data.shape)).encode("ascii"))
    digest.update(data.tobytes())
    return digest.hexdigest()


def model_to_bytes(model: HmmModel) -> bytes:
    """The exact bytes :func:`write_model` writes for ``model``."""
    return canonical_json(model.to_json_dict()).encode("utf-8")


def write_model(model: HmmModel, path: Path) -> Path:
    """Write ``model`` as a ``pipeline.hmm/1`` JSON file (atomically); return the path."""
    write_bytes_atomic(Path(path), model_to_bytes(model))
    return Path(path)


# --- validating reader --------------------------------------------------------------------


def _require(source: Path, obj: Mapping[str, Any], key: str, kind: type | tuple[type, ...], where: str = "") -> Any:
    name = f"{where}{key}"
    if key not in obj:
        raise ModelFileError(source, name, "missing")
    value = obj[key]
    # bool is an int subclass: never accept it where a number is wanted.
    if isinstance(value, bool) and kind is not bool:
        raise ModelFileError(source, name, f"expected {_kind_name(kind)}, got {value!r}")
    if not isinstance(value, kind):
        raise ModelFileError(source, name, f"expected {_kind_name(kind)}, got {type(value).__name__}")
    return value


def _kind_name(kind: type | tuple[type, ...]) -> str:
    if isinstance(kind, tuple):
        return " or ".join(k.__name__ for k in kind)
    return kind.__name__


def _string_list(source: Path, obj: Mapping[str, Any], key: str) -> tuple[str, ...]:
    value = _require(source, obj, key, list)
    if not value or not all(isinstance(item, str) and item for item in value):
        raise ModelFileError(source, key, f"expected a non-empty list of non-empty strings, got {value!r}")
    return tuple(value)


def model_from_json_dict(obj: Any, source: Path | str = "<model>") -> HmmModel:
    """Validate a parsed model document and build the :class:`HmmModel`; raise ModelFileError."""
    source = Path(source)
    if not isinstance(obj, dict):
        raise ModelFileError(source, "", f"expected a JSON object, got {type(obj).__name__}")
    unknown = sorted(set(obj) - _TOP_KEYS)
    if unknown:
        raise ModelFileError(source, unknown[0], f"unknown key (expected only {sorted(_TOP_KEYS)})")
    fmt = _require(source, obj, "format", str)
    if fmt != FORMAT:
        raise ModelFileError(source, "format", f"expected {FORMAT!r}, got {fmt!r}")
    for key, expected in (("kind", "GaussianHMM"), ("covariance_type", "full")):
        if _require(source, obj, key, str) != expected:
            raise ModelFileError(source, key, f"expected {expected!r}, got {obj[key]!r}")
    n_states = _require(source, obj, "n_states", int)
    window = _require(source, obj, "window", int)
    features = _string_list(source, obj, "features")
    conditions = _string_list(source, obj, "conditions")
    intent = _require(source, obj, "intent", str)
    method = _require(source, obj, "method", str)
    if n_states < 1:
        raise ModelFileError(source, "n_states", f"expected a positive integer, got {n_states}")
    shapes = {
        "startprob": (n_states,),
        "transmat": (n_states, n_states),
        "means": (n_states, len(features)),
        "covars": (n_states, len(features), len(features)),
    }
    arrays: dict[str, np.ndarray] = {}
    for key, shape in shapes.items():
        value = _require(source, obj, key, list)
        try:
            arrays[key] = _float_array(key, value, shape)
        except ValueError as exc:
            raise _from_value_error(source, exc) from None
    try:
        params = HmmParams(**arrays)
    except ValueError as exc:
        raise _from_value_error(source, exc) from None

    training_obj = _require(source, obj, "training", dict)
    unknown = sorted(set(training_obj) - _TRAINING_KEYS)
    missing = sorted(_TRAINING_KEYS - set(training_obj))
    if unknown:
        raise ModelFileError(source, f"training.{unknown[0]}", "unknown key")
    if missing:
        raise ModelFileError(source, f"training.{missing[0]}", "missing")
    where = "training."
    log_likelihood = _require(source, training_obj, "log_likelihood", (int, float), where)
    if not math.isfinite(log_likelihood):
        raise ModelFileError(source, "training.log_likelihood", f"expected a finite number, got {log_likelihood!r}")
    config = _require(source, training_obj, "config", dict, where)
    config_sha = _require(source, training_obj, "config_sha256", str, where)
    if json_sha256(config) != config_sha:
        raise ModelFileError(source, "training.config_sha256", "does not match the hash of training.config")
    floor_events = _require(source, training_obj, "floor_events", list, where)
    if not all(isinstance(event, str) for event in floor_events):
        raise ModelFileError(source, "training.floor_events", "expected a list of strings")
    training = TrainingRecord(
        data_sha256=_require(source, training_obj, "data_sha256", str, where),
        n_sequences=_require(source, training_obj, "n_sequences", int, where),
        log_likelihood=float(log_likelihood),
        restart=_require(source, training_obj, "restart", int, where),
        n_iter=_require(source, training_obj, "n_iter", int, where),
        converged=_require(source, training_obj, "converged", bool, where),
        config=config,
        config_sha256=config_sha,
        floor_events=tuple(floor_events),
    )
    versions = _require(source, obj, "library_versions", dict)
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in versions.items()):
        raise ModelFileError(source, "library_versions", "expected a mapping of names to version strings")
    try:
        return HmmModel(
            params=params,
            features=features,
            window=window,
            intent=intent,
            conditions=conditions,
            method=method,
            training=training,
            library_versions=versions,
        )
    except ValueError as exc:
        raise _from_value_error(source, exc) from None


def _from_value_error(source: Path, exc: ValueError) -> ModelFileError:
    # Our ValueErrors start with the attribute name ("covars[1] must be ..."): make it the field.
    message = str(exc)
    field_name, _, problem = message.partition(" ")
    return ModelFileError(source, field_name, problem)


def _reject_constant(token: str) -> float:
    raise ValueError(f"non-finite number {token} is not allowed")


def read_model(path: Path | str) -> HmmModel:
    """Read and validate a model file; raise :class:`ModelFileError` on anything unexpected.

    Checks: JSON syntax (no NaN/Infinity), the format tag, known keys only, types, shapes
    against ``n_states`` and ``features``, finite values, stochastic ``startprob`` and
    ``transmat`` rows (within ``STOCHASTIC_TOL``), symmetric positive-definite covariances
    (Cholesky), and that ``training.config_sha256`` is the hash of ``training.config``.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelFileError(path, "", f"cannot read model file ({exc.__class__.__name__}: {exc})") from None
    try:
        obj = json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:
        raise ModelFileError(path, "", f"expected JSON, got a parse error ({exc})") from None
    return model_from_json_dict(obj, path)
