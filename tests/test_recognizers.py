"""The recognizers: SwitchFunc hysteresis, the 4HMMs switch block, streaming = batch."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from pipeline.model_file import HmmModel, HmmParams, TrainingRecord
from pipeline.recognizers import FourHMMs, SwitchFunc, SwitchFuncParams, TwoHMMs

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
    pairs = {R: (_random_model(rng, R, shift=-3), _random_model(rng, T, shift=3)),
             T: (_random_model(rng, R, shift=-2), _random_model(rng, T, shift=2))}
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
