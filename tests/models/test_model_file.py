"""Model files: exact round trip, deterministic bytes, and the loader's refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.core.errors import ModelFileError
from pipeline.models.model_file import HmmModel, HmmParams, TrainingRecord, json_sha256, model_to_bytes, read_model, write_model


def random_params(rng: np.random.Generator, n_states: int = 3, n_features: int = 3) -> HmmParams:
    factors = rng.normal(size=(n_states, n_features, n_features))
    covars = factors @ factors.transpose(0, 2, 1) + 0.1 * np.eye(n_features)
    return HmmParams(
        startprob=rng.dirichlet(np.ones(n_states)),
        transmat=rng.dirichlet(np.ones(n_states), size=n_states),
        means=rng.normal(size=(n_states, n_features)),
        covars=covars,
    )


def make_model(rng: np.random.Generator) -> HmmModel:
    config = {"n_iter": 10, "tol": 0.01, "seed": 3}
    return HmmModel(
        params=random_params(rng),
        features=("ty", "tz", "fx"),
        window=25,
        intent="rotation",
        conditions=("rotation", "translation"),
        method="2HMMs_RotTra",
        training=TrainingRecord(
            data_sha256="ab" * 32,
            n_sequences=60,
            log_likelihood=-1234.5,
            restart=1,
            n_iter=7,
            converged=True,
            config=config,
            config_sha256=json_sha256(config),
            floor_events=("restart 0: something floored",),
        ),
        library_versions={"hmmlearn": "0.3.3"},
    )


def test_round_trip_is_exact_and_bytes_are_deterministic(tmp_path: Path, seed: int) -> None:
    model = make_model(np.random.default_rng(seed))
    path = write_model(model, tmp_path / "m.json")
    loaded = read_model(path)
    for name in ("startprob", "transmat", "means", "covars"):
        np.testing.assert_array_equal(getattr(loaded.params, name), getattr(model.params, name))
    assert loaded.features == model.features and loaded.window == 25 and loaded.intent == "rotation"
    assert loaded.conditions == ("rotation", "translation")
    assert loaded.training.floor_events == model.training.floor_events
    assert model_to_bytes(loaded) == path.read_bytes()
    assert not list(tmp_path.glob(".*.tmp")), "atomic write left a temporary file"


def _document(tmp_path: Path, seed: int) -> dict:
    path = write_model(make_model(np.random.default_rng(seed)), tmp_path / "good.json")
    return json.loads(path.read_text())


def _set(doc: dict, dotted: str, value) -> dict:
    target = doc
    keys = dotted.split(".")
    for key in keys[:-1]:
        target = target[key]
    target[keys[-1]] = value
    return doc


BAD_DOCUMENTS = {
    "wrong format": (lambda d: _set(d, "format", "pipeline.hmm/0"), "format"),
    "unknown key": (lambda d: _set(d, "pickle", "gASV"), "pickle"),
    "missing key": (lambda d: (d.pop("transmat"), d)[1], "transmat"),
    "shape": (lambda d: _set(d, "means", d["means"][:2]), "means"),
    "row sum": (lambda d: _set(d, "transmat", [[0.5, 0.2, 0.2]] + d["transmat"][1:]), "transmat"),
    "negative probability": (lambda d: _set(d, "startprob", [1.2, -0.1, -0.1]), "startprob"),
    "asymmetric covariance": (
        lambda d: _set(d, "covars", [[[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]] + d["covars"][1:]),
        "covars[0]",
    ),
    "not positive definite": (
        lambda d: _set(d, "covars", [[[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]] + d["covars"][1:]),
        "covars[0]",
    ),
    "string number": (lambda d: _set(d, "means", [["1", 0.0, 0.0]] + d["means"][1:]), "means"),
    "features vs means": (lambda d: _set(d, "features", ["ty", "tz"]), "means"),
    "duplicate features": (lambda d: _set(d, "features", ["ty", "ty", "fx"]), "features"),
    "bool window": (lambda d: _set(d, "window", True), "window"),
    "bad intent": (lambda d: _set(d, "intent", "rest"), "intent"),
    "config hash": (lambda d: _set(d, "training.config.seed", 4), "training.config_sha256"),
    "unknown training key": (lambda d: _set(d, "training.extra", 1), "training.extra"),
    "n_states": (lambda d: _set(d, "n_states", 2), "startprob"),
}


@pytest.mark.parametrize("case", sorted(BAD_DOCUMENTS))
def test_loader_refuses_bad_documents(tmp_path: Path, seed: int, case: str) -> None:
    mutate, field = BAD_DOCUMENTS[case]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(mutate(_document(tmp_path, seed))))
    with pytest.raises(ModelFileError) as info:
        read_model(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {field}:"), message
    assert "\n" not in message


@pytest.mark.parametrize(
    "text, problem",
    [
        ("", "expected JSON"),
        ("{not json", "expected JSON"),
        ('{"means": NaN}', "expected JSON"),
        ("[1, 2]", "expected a JSON object"),
        ("\x80\x81", "cannot read"),
    ],
)
def test_loader_refuses_non_documents(tmp_path: Path, text: str, problem: str) -> None:
    path = tmp_path / "bad.json"
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(ModelFileError, match=problem):
        read_model(path)


def test_loader_refuses_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match="cannot read"):
        read_model(tmp_path / "absent.json")


def test_params_reject_non_finite_and_are_read_only(seed: int) -> None:
    params = random_params(np.random.default_rng(seed))
    with pytest.raises(ValueError, match="means must be finite"):
        HmmParams(params.startprob, params.transmat, np.full_like(params.means, np.nan), params.covars)
    with pytest.raises(ValueError):
        params.means[0, 0] = 1.0
