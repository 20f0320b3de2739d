"""The recognizers: SwitchFunc hysteresis, the 4HMMs switch block, streaming = batch."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import polars as pl
import pytest

from pipeline.models.model_file import HmmModel, HmmParams, TrainingRecord
from pipeline.recognize.recognizers import FourHMMs, SwitchFunc, SwitchFuncParams, TwoHMMs

R, T = "rotation", "translation"


def _random_model(rng, intent, n_states=3, window=10, shift=0.0):
    means = rng.normal(scale=2.0, size=(n_states, 3)) + shift
    a = rng.normal(size=(n_states, 3, 3))
    covars = a @ a.transpose(0, 2, 1) + 0.5 * np.eye(3)
    transmat = rng.dirichlet(np.ones(n_states), size=n_states)
    params = HmmParams(rng.dirichlet(np.ones(n_states)), transmat, means, covars)
    record = TrainingRecord("0" * 64, 1, 0.0, 0, 1, True, {}, "0" * 64)
    return HmmModel(params, ("ty", "tz", "fx"), window, intent, ("rotation",), "test", record)


def _frames(rng, n=120):
    # Stretches alternating around -3 and +3 so that models shifted there take turns winning.
    level = np.where((np.arange(n) // 30) % 2 == 0, -3.0, 3.0)
    x = level[:, None] + rng.normal(size=(n, 6))
    return pl.DataFrame({a: x[:, i] for i, a in enumerate(("fx", "fy", "fz", "tx", "ty", "tz"))})


def test_switchfunc_hysteresis_both_thresholds_both_directions():
    sf = SwitchFunc(SwitchFuncParams(f0=6.47, delta=5.33))  # thesis values: translation above 11.80 N
    trace = [0, 6.0, 10.0, 11.8, 11.81, 9.0, 6.5, 6.47, 6.46, 8.0, 11.0, 12.0]
    decided = [sf.step(np.array([f, 0, 0, 0, 0, 0])).decided for f in trace]
    assert decided == [R, R, R, R, T, T, T, T, R, R, R, T]
    # The magnitude uses fy too: 9 N along x and 9 N along y is 12.7 N.
    sf.reset()
    assert sf.step(np.array([9.0, 9.0, 0, 0, 0, 0])).decided == T
    assert SwitchFunc(SwitchFuncParams(1, 1), initial=T).step(np.array([1.5, 0, 0, 0, 0, 0])).decided == T


def test_switchfunc_params_follow_eqs_25_26():
    rng = np.random.default_rng(0)
    fx, fy = rng.normal(5, 3, 1000), rng.normal(0, 3, 1000)
    p = SwitchFuncParams.from_forces(fx, fy)
    magnitude = np.hypot(fx, fy)
    assert p.f0 == pytest.approx(magnitude.mean() - magnitude.std(ddof=1) / 2)
    assert p.delta == pytest.approx(magnitude.std(ddof=1))


def test_switch_block_needs_the_other_pair_to_agree(rng):
    pairs = {R: (_random_model(rng, R), _random_model(rng, T)), T: (_random_model(rng, R), _random_model(rng, T))}
    four = FourHMMs(pairs, initial=R)
    # Hand-made likelihoods: (llr, llt) per pair and tick.
    ticks = [
        {R: (-1, -2), T: (-5, -1)},  # rotation pair says R: stay R
        {R: (-3, -1), T: (-1, -5)},  # rotation pair says T → pending T, still R
        {R: (-3, -1), T: (-1, -5)},  # translation pair consulted, says R: no switch
        {R: (-3, -1), T: (-5, -1)},  # rotation pair says T again → pending
        {R: (-1, -2), T: (-5, -1)},  # translation pair says T: switch to T
        {R: (-1, -2), T: (-5, -1)},  # translation pair says T: stay
    ]
    out = [four._decide(t) for t in ticks]
    assert [d.decided for d in out] == [R, R, R, R, T, T]
    # The reported likelihoods are those of the pair consulted at that tick.
    assert [(d.ll_rotation, d.ll_translation) for d in out][1:3] == [(-3, -1), (-1, -5)]


@pytest.mark.parametrize("warmup", ["wait", "zeros"])
def test_streaming_equals_batch(rng, warmup):
    frames = _frames(rng)
    samples = frames.select("fx", "fy", "fz", "tx", "ty", "tz").to_numpy()
    two = TwoHMMs("2HMMs_RotTra", _random_model(rng, R, shift=-3), _random_model(rng, T, shift=3), warmup=warmup)
    pairs = {
        R: (_random_model(rng, R, shift=-3), _random_model(rng, T, shift=3)),
        T: (_random_model(rng, R, shift=-2), _random_model(rng, T, shift=2)),
    }
    four = FourHMMs(pairs, warmup=warmup)
    sf = SwitchFunc(SwitchFuncParams(f0=1.0, delta=1.0))
    for recognizer in (two, four, sf):
        batch = recognizer.batch(frames)
        recognizer.reset()
        stream = [recognizer.step(s) for s in samples]
        assert batch["predicted"].to_list() == [d.decided for d in stream], recognizer.name
        np.testing.assert_allclose(batch["ll_rotation"].to_numpy(), [d.ll_rotation for d in stream], rtol=0, atol=1e-8)
        assert len(set(batch["predicted"])) == 2 or recognizer is sf, "a test stream that never switches proves little"
    if warmup == "wait":
        assert two.batch(frames)["ll_rotation"][:9].is_nan().all()


def _intent_sequences(rng, centre, n, length):
    # Smooth (AR(1)) wanderings around an intent's typical (ty, tz, fx): windows like a push.
    x, dev = np.empty((n, length, 3)), rng.normal(size=(n, 3))
    for t in range(length):
        dev = 0.8 * dev + rng.normal(scale=0.6, size=(n, 3))
        x[:, t] = centre + dev
    return x


# Typical (ty, tz, fx) of each intent, shifted a little in each robot mode.
_CENTRES = {(R, R): (2.0, -1.0, 0.5), (R, T): (0.3, 0.2, 3.0), (T, R): (1.6, -0.6, 1.0), (T, T): (0.1, 0.4, 3.5)}


@pytest.fixture(scope="module")
def trained_pairs():
    """Four small HMMs trained with pipeline.models.hmm.train_hmm, one per (robot mode, intent)."""
    from pipeline.models.hmm import HmmTrainingConfig, train_hmm

    rng = np.random.default_rng(2016)
    config = HmmTrainingConfig(n_iter=30, n_restarts=1, seed=3)
    pairs = {}
    for mode, n_states in ((R, (3, 5)), (T, (7, 2))):
        pair = []
        for intent, states in zip((R, T), n_states):
            trained = train_hmm(_intent_sequences(rng, np.array(_CENTRES[mode, intent]), 40, 25), states, config)
            pair.append(HmmModel(trained.params, ("ty", "tz", "fx"), 25, intent, (mode,), "4HMMs", trained.record))
        pairs[mode] = tuple(pair)
    return pairs


def _long_stream(rng, n_ticks):
    # Stretches of 40-200 ticks of one intent at a time, as a person alternating pushes.
    x = rng.normal(scale=0.5, size=(n_ticks, 6))
    t, intent = 0, R
    while t < n_ticks:
        length = int(rng.integers(40, 200))
        x[t : t + length, [4, 5, 0]] = _intent_sequences(rng, np.array(_CENTRES[R, intent]), 1, length)[0][: n_ticks - t]
        t, intent = t + length, T if intent == R else R
    return x


@pytest.mark.parametrize("warmup", ["wait", "zeros"])
def test_four_hmms_stream_equals_batch_on_trained_models(trained_pairs, seed, warmup):
    # The 10,000-tick stream the streaming benchmark times: every decision of step() must be
    # the batch face's, and the likelihoods score_stream's.
    samples = _long_stream(np.random.default_rng(seed), 10_000)
    frames = pl.DataFrame({a: samples[:, i] for i, a in enumerate(("fx", "fy", "fz", "tx", "ty", "tz"))})
    four = FourHMMs(trained_pairs, warmup=warmup)
    batch = four.batch(frames)
    four.reset()
    stream = [four.step(s) for s in samples]
    assert batch["predicted"].to_list() == [d.decided for d in stream]
    for column in ("ll_rotation", "ll_translation"):
        np.testing.assert_allclose(batch[column].to_numpy(), [getattr(d, column) for d in stream], rtol=1e-13, atol=0, equal_nan=True)
    switches = sum(a.decided != b.decided for a, b in zip(stream, stream[1:]))
    assert switches >= 20, f"a stream with {switches} switches proves little"
    two = TwoHMMs("2HMMs_RotTra", *trained_pairs[R], warmup=warmup)
    batch = two.batch(frames)
    two.reset()
    assert batch["predicted"].to_list() == [two.step(s).decided for s in samples]


def test_streaming_faces_run_without_polars(tmp_path, rng):
    # A robot loads model files and steps 4HMMs and the others: no polars (nor mujoco) needed.
    from dataclasses import replace

    from pipeline.models.model_file import json_sha256, write_model

    paths = []
    for k, intent in enumerate((R, T, R, T)):
        model = _random_model(rng, intent, n_states=2 + k, window=25)
        path = tmp_path / f"m{k}.json"
        write_model(replace(model, training=replace(model.training, config_sha256=json_sha256({}))), path)
        paths.append(str(path))
    code = """
import sys
import numpy as np
import pipeline.recognize.recognizers as rec
from pipeline.models.model_file import read_model

m = [read_model(p) for p in sys.argv[1:]]
recognizers = [rec.FourHMMs({"rotation": (m[0], m[1]), "translation": (m[2], m[3])}, warmup="zeros"),
               rec.TwoHMMs("2HMMs_RotTra", m[0], m[1]), rec.SwitchFunc(rec.SwitchFuncParams(6.47, 5.33))]
for sample in np.random.default_rng(0).normal(scale=3.0, size=(300, 6)):
    decisions = [r.step(sample).decided for r in recognizers]
assert all(d in ("rotation", "translation") for d in decisions)
print(",".join(name for name in ("polars", "mujoco") if name in sys.modules) or "none")
"""
    result = subprocess.run([sys.executable, "-c", code, *paths], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "none", f"imported on the streaming path: {result.stdout.strip()}"


def test_step_refuses_a_sample_of_the_wrong_shape(rng):
    four = FourHMMs({R: (_random_model(rng, R), _random_model(rng, T)), T: (_random_model(rng, R), _random_model(rng, T))})
    with pytest.raises(ValueError, match="sample must have shape"):
        four.step(np.zeros(3))


# --- the fifth method's faces: derived features and fitted decision rules ----------------

DERIVED = ("ty", "tz", "fx", "d_ty", "d_tz", "d_fx", "norm_ty_tz")


def test_derived_features_streaming_equal_batch_and_their_definitions():
    from pipeline.recognize.recognizers import FeatureStream

    rng = np.random.default_rng(4)
    wrench = rng.normal(size=(50, 6))
    stream = FeatureStream(DERIVED)
    pushed = np.array([stream.push(row.tolist()) for row in wrench])
    batch = stream.batch(wrench)
    np.testing.assert_array_equal(pushed, batch)
    ty, tz, fx = wrench[:, 4], wrench[:, 5], wrench[:, 0]
    np.testing.assert_allclose(batch[:, 3], np.diff(ty, prepend=ty[0]))  # 0 at the trial's first tick
    np.testing.assert_allclose(batch[:, 5], np.diff(fx, prepend=fx[0]))
    np.testing.assert_allclose(batch[:, 6], np.hypot(ty, tz))
    stream.reset()
    assert stream.push(wrench[7].tolist())[3] == 0.0  # a new trial: no tick before the first
    with pytest.raises(ValueError, match="d_<axis>"):
        FeatureStream(("ty", "d_speed"))


def _random_derived_model(rng, intent, features, window=8, shift=0.0):
    n_states, f = 2, len(features)
    a = rng.normal(size=(n_states, f, f))
    params = HmmParams(
        rng.dirichlet(np.ones(n_states)),
        rng.dirichlet(np.ones(n_states), size=n_states),
        rng.normal(size=(n_states, f)) + shift,
        a @ a.transpose(0, 2, 1) + 0.5 * np.eye(f),
    )
    return HmmModel(
        params,
        features,
        window,
        intent,
        ("rotation", "translation"),
        "2HMMs_CV",
        TrainingRecord("0" * 64, 1, 0.0, 0, 1, True, {}, "0" * 64),
    )


@pytest.mark.parametrize("rule_kind", ["ll", "threshold", "logistic"])
def test_two_hmms_with_derived_features_and_a_fitted_rule_streaming_equals_batch(rule_kind):
    from pipeline.recognize.recognizers import LikelihoodRule

    rng = np.random.default_rng(8)
    features = ("ty", "fx", "d_ty", "d_fx")
    rules = {
        "ll": LikelihoodRule(),
        "threshold": LikelihoodRule("threshold", threshold=0.05),
        "logistic": LikelihoodRule("logistic", coef=(1.5, -1.2), intercept=0.2, centre=(-6.0, -6.5), scale=(2.0, 2.5)),
    }
    rec = TwoHMMs(
        "2HMMs_CV",
        _random_derived_model(rng, R, features, shift=-1.0),
        _random_derived_model(rng, T, features, shift=1.0),
        warmup="zeros",
        rule=rules[rule_kind],
    )
    frames = _frames(rng)
    batch = rec.batch(frames)
    wrench = frames.select("fx", "fy", "fz", "tx", "ty", "tz").to_numpy()
    rec.reset()
    streamed = [rec.step(row) for row in wrench]
    assert [d.decided for d in streamed] == batch["predicted"].to_list()
    np.testing.assert_allclose([d.ll_rotation for d in streamed], batch["ll_rotation"].to_numpy(), rtol=1e-9)
    # The scalar vote is the vectorised rule, window by window.
    per_tick = np.stack([batch["ll_rotation"].to_numpy(), batch["ll_translation"].to_numpy()], axis=1) / 8
    votes = [rules[rule_kind].vote(a, b, 8) for a, b in zip(batch["ll_rotation"], batch["ll_translation"])]
    assert votes == [R if r else T for r in rules[rule_kind].rotation(per_tick)]
    assert len(set(batch["predicted"].to_list())) == 2  # both intents decided somewhere: the test can tell


def test_rule_file_round_trip_and_refusals(tmp_path):
    from pipeline.core.errors import ModelFileError
    from pipeline.recognize.recognizers import LikelihoodRule, read_rule, rule_to_bytes

    path = tmp_path / "rule.json"
    rule = LikelihoodRule("logistic", coef=(1.0, -2.0), intercept=0.5, centre=(1.0, 2.0), scale=(1.0, 3.0))
    path.write_bytes(rule_to_bytes(rule, "2HMMs_CV", 20))
    assert read_rule(path, 20) == rule
    with pytest.raises(ModelFileError, match="window: expected the models' window 25, got 20"):
        read_rule(path, 25)
    cases = {
        '{"format": "pipeline.likelihood_rule/1", "kind": "median", "method": "m", "window": 20}': "kind: expected one of",
        '{"format": "pipeline.likelihood_rule/1", "kind": "threshold", "method": "m", "window": 20}': "threshold_per_tick: missing",
        '{"format": "pipeline.likelihood_rule/1", "kind": "ll", "method": "m", "window": 20, "x": 1}': "x: unknown key",
        '{"format": "pipeline.likelihood_rule/1", "kind": "threshold", "method": "m", "window": 20, "threshold_per_tick": NaN}': "must be finite",
        '{"format": "pipeline.likelihood_rule/1", "kind": "threshold", "method": "m", "window": 20, "threshold_per_tick": "0"}': "must be finite",
        "[1, 2]": "expected a JSON object",
        '{"format": "pipeline.hmm/1"}': "format: expected 'pipeline.likelihood_rule/1'",
    }
    for text, message in cases.items():
        path.write_text(text)
        with pytest.raises(ModelFileError, match=message.replace("(", r"\(")):
            read_rule(path, 20)


def test_a_registered_method_is_built_from_the_folder_it_names(tmp_path, rng, monkeypatch):
    """A catalog entry is all a method needs when it reuses a recognizer: its builder, and the folder
    it reads (here 2HMMs_RotTra's); an unknown name is refused naming the registered ones."""
    from pipeline.core import catalog
    from pipeline.core.errors import ConfigError
    from pipeline.recognize.factory import RecognizerConfig, recognizers_for
    from pipeline.models.model_file import json_sha256, write_model

    folder = tmp_path / "2HMMs_RotTra"
    folder.mkdir()
    for intent, shift in ((R, -3.0), (T, 3.0)):
        model = _random_model(rng, intent, shift=shift)
        record = dataclasses.replace(model.training, config_sha256=json_sha256({}))
        write_model(dataclasses.replace(model, training=record), folder / f"{intent}.json")
    extra = catalog.Method(
        "2HMMs_RotTra_b",
        "#999999",
        "test",
        "predicted_hmm2",
        "grid:8",
        ("selection.json",),
        "two_hmms",
        models_from="2HMMs_RotTra",
        thesis=False,
    )
    monkeypatch.setitem(catalog.METHODS, extra.name, extra)
    (built,) = recognizers_for([extra.name], tmp_path, RecognizerConfig(), None)
    (reference,) = recognizers_for(["2HMMs_RotTra"], tmp_path, RecognizerConfig(), None)
    assert isinstance(built, TwoHMMs) and built.name == "2HMMs_RotTra_b"
    frames = _frames(rng)
    assert built.batch(frames)["predicted"].to_list() == reference.batch(frames)["predicted"].to_list()
    with pytest.raises(ConfigError, match="expected one of 2HMMs_OnlyImp, 2HMMs_RotTra, 4HMMs, SwitchFunc"):
        recognizers_for(["3HMMs"], tmp_path, RecognizerConfig(), None)
