"""The sensor's noise model and the grip's mounting offset: the simulated rest noise has
the configured tick-to-tick change and lag-1 autocorrelation, the identification recovers known
noise parameters and a known offset, and the noise is a function of the seed alone."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pipeline.studies.identify_estimators import _Moments, grip_offset, rest_noise, smooth_autocorrelation
from pipeline.sim import SimConfig, fixed_mode, run_loop
from pipeline.sim.scene import build_scene
from pipeline.sim.sensor import SensorModel

from test_identify import _frames, _sim_frames

TICK = 0.04
STEPS = 4  # 100 Hz samples per 25 Hz tick: a tick takes the latest sample


def rest_frames(sensor_cfg, seed: int, n_stretches: int, stretch_s: float):
    """Still stretches of the sensor's noise at 25 Hz, each from its own generator (as simulate_check runs them)."""
    import polars as pl

    parts, n = [], int(round(stretch_s / TICK))
    zero = np.zeros(6)
    for k in range(n_stretches):
        sensor = SensorModel(sensor_cfg, np.random.default_rng([seed, k]), TICK / STEPS)
        samples = np.array([sensor.read(zero, 0.0) for _ in range(n * STEPS)])[STEPS - 1 :: STEPS]
        parts.append(
            _frames(
                np.arange(n) * TICK,
                samples - sensor_cfg.offset,
                np.full(n, 0.3),
                np.full(n, 0.1),
                np.full(n, 1.0),
                trial_id=f"rest_{k:02d}",
            )
        )
    return pl.concat(parts)


def quiet_bias(cfg):
    return dataclasses.replace(cfg, ty_bias="none")


def test_rest_noise_has_the_configured_tick_to_tick_change_and_lag1():
    cfg = quiet_bias(SimConfig().sensor)
    frames = rest_frames(cfg, 1, n_stretches=24, stretch_s=10.0)
    rest = rest_noise(frames)
    white, smooth, drift = (np.asarray(v) for v in (cfg.white_sd, cfg.smooth_sd, cfg.drift_sd))
    rho_smooth = np.array([smooth_autocorrelation(np.array([TICK]), tau)[0] for tau in cfg.smooth_tau_s])
    step = np.sqrt(2 * white**2 + 2 * smooth**2 * (1 - rho_smooth) + 2 * drift**2 * (1 - math.exp(-TICK / cfg.drift_tau_s)))
    np.testing.assert_allclose(rest.step_sd, step, rtol=0.05)  # ~6000 steps: sd known to ~1 %
    # lag 1 about each stretch's mean: the model's expectation on the same ticks
    n = int(round(10.0 / TICK))
    moments = _Moments([(np.zeros((n, 6)), np.ones(n, bool))] * 24, 1, 25)
    lag = np.arange(n + 1) * TICK
    for i in (0, 4, 5):
        parts = [
            white[i] ** 2 * moments.expected((lag == 0).astype(float)),
            smooth[i] ** 2 * moments.expected(smooth_autocorrelation(lag, cfg.smooth_tau_s[i])),
            drift[i] ** 2 * moments.expected(np.exp(-lag / cfg.drift_tau_s)),
        ]
        total = sum(parts)
        assert rest.lag1[i] == pytest.approx(total[1] / total[0], abs=0.02), i
        assert rest.lag1[i] > 0.8  # smooth like the real log's (0.92–0.97), not white


def test_identification_recovers_known_noise_parameters():
    cfg = quiet_bias(
        dataclasses.replace(
            SimConfig().sensor,
            white_sd=(0.3, 0.2, 0.3, 0.03, 0.02, 0.03),
            smooth_sd=(0.9, 0.8, 1.0, 0.12, 0.18, 0.25),
            smooth_tau_s=(0.12, 0.2, 0.3, 0.15, 0.25, 0.4),
            drift_sd=(2.0, 1.5, 1.0, 0.25, 0.4, 0.6),
            drift_tau_s=100.0,
        )
    )
    model = rest_noise(rest_frames(cfg, 2, n_stretches=80, stretch_s=8.0)).model
    assert model.drift_tau_s in (100.0, 300.0)  # stretches of 8 s cannot tell these apart
    np.testing.assert_allclose(model.white_sd, cfg.white_sd, rtol=0.15)
    np.testing.assert_allclose(model.smooth_sd, cfg.smooth_sd, rtol=0.15)
    np.testing.assert_allclose(model.smooth_tau_s, cfg.smooth_tau_s, rtol=0.2)
    np.testing.assert_allclose(model.drift_sd, cfg.drift_sd, rtol=0.25)  # 80 offsets: sd known to ~8 %


def test_noise_is_a_function_of_the_seed_and_starts_stationary():
    cfg = SimConfig().sensor
    zero = np.zeros(6)

    def draw(seed, n=3000):
        sensor = SensorModel(cfg, np.random.default_rng(seed), 0.01)
        return np.array([sensor.read(zero, 0.0) for _ in range(n)])

    a, b, c = draw(7), draw(7), draw(8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # the first samples are as spread as later ones (no transient from a zero state): over many seeds
    starts = np.array([draw(s, 1)[0] for s in range(400)]) - cfg.offset
    expected = np.sqrt(np.square(cfg.white_sd) + np.square(cfg.smooth_sd) + np.square(cfg.drift_sd))
    np.testing.assert_allclose(starts[:, [0, 1, 5]].std(axis=0), expected[[0, 1, 5]], rtol=0.15)


# ----------------------------------------------------------------------------- the grip's offset


def test_board_hangs_below_the_sensor_so_a_push_along_it_makes_a_ty():
    cfg = SimConfig()
    perfect = dataclasses.replace(cfg, sensor=dataclasses.replace(cfg.sensor, kind="perfect"))
    d, weight = cfg.board.grip_offset_m, cfg.board.mass_kg * 9.81

    class Push:  # along the board, then sideways (N, at H)
        finished = False

        def __init__(self, along, side):
            self.along, self.side = along, side

        def initial_lift(self):
            return 0.0

        def step(self, x, y, yaw, vx, vy, wz):
            c, s = math.cos(yaw), math.sin(yaw)
            return (c * self.along - s * self.side, s * self.along + c * self.side, 0.0), 0.0, "rest"

    scene = build_scene(perfect)
    for along, side, mode in ((8.0, 0.0, "translation"), (0.0, 6.0, "translation")):
        rec = run_loop(
            perfect,
            scene,
            (0.0, 0.0, 0.4),
            Push(along, side),
            fixed_mode(mode),
            mode,
            SensorModel(perfect.sensor, np.random.default_rng(0), 0.01),
            1.5,
        )
        fx, fy, _, tx, ty, tz = rec.wrench_raw[-1] - perfect.sensor.offset
        assert tx == pytest.approx(d * fy, abs=1e-3)
        assert ty == pytest.approx(weight * cfg.board.length_m / 2 - d * fx, abs=1e-3)  # the weight's moment as before
        assert tz == pytest.approx(cfg.board.length_m * fy, rel=0.05, abs=1e-3)


# With the sensor's noise a small offset drowns (Tx's noise, ~0.3 N·m, exceeds 3 cm × a few N); without it
# the yaw motion's inertial torques about x (the board's centre of mass lies below R) still blur the line.
@pytest.mark.parametrize("kind, offset, rel", [("perfect", 0.03, 0.05), ("model", 0.07, 0.15)])
def test_offset_identification_recovers_the_simulators_offset(seed, kind, offset, rel):
    cfg = SimConfig()
    cfg = dataclasses.replace(
        cfg, board=dataclasses.replace(cfg.board, grip_offset_m=offset), sensor=dataclasses.replace(cfg.sensor, kind=kind)
    )
    frames = _sim_frames(cfg, "train_impedance", "train_impedance_01", seed)
    grip = grip_offset(frames)
    assert grip.n_tx > 50
    assert grip.from_tx_m == pytest.approx(offset, rel=rel)
    assert grip.offset_m == grip.from_tx_m


# ----------------------------------------------------------------------------- vibration while moving


def _ticks(sensor_cfg, speed: float, seed: int = 3, seconds: float = 120.0) -> np.ndarray:
    """The sensor's readings at 25 Hz (the latest 100 Hz sample of each tick) with the flange at ``speed``."""
    sensor = SensorModel(quiet_bias(sensor_cfg), np.random.default_rng(seed), TICK / STEPS)
    zero = np.zeros(6)
    n = int(round(seconds / TICK)) * STEPS
    return np.array([sensor.read(zero, 0.0, speed) for _ in range(n)])[STEPS - 1 :: STEPS]


def _roughness(ticks: np.ndarray) -> np.ndarray:
    return ticks[1:-1] - 0.5 * (ticks[:-2] + ticks[2:])


def test_the_estimate_vibrates_while_the_flange_moves_as_the_log_says():
    """Still: only the smooth rest noise; at full motion the roughness adds the configured excess."""
    from pipeline.sim.sensor import motion_gain, roughness_gain

    cfg = SimConfig().sensor
    still, moving = _roughness(_ticks(cfg, 0.0)), _roughness(_ticks(cfg, 0.3))
    slow = _roughness(_ticks(cfg, cfg.vibration_speed_scale_m_s))
    gain = roughness_gain(cfg, TICK / STEPS)
    for i, sd in enumerate(cfg.vibration_sd):  # the two sources: fx and fy
        excess = sd**2 * gain
        assert moving[:, i].var() - still[:, i].var() == pytest.approx(excess, rel=0.1)
        g = motion_gain(cfg, cfg.vibration_speed_scale_m_s)
        assert g == pytest.approx(1 - math.exp(-1))
        assert slow[:, i].var() - still[:, i].var() == pytest.approx(g * g * excess, rel=0.15)
    # the real log's roughness at rest is far below its roughness when moving (0.19 vs 1.05 N on fx)
    assert moving[:, 0].std() > 3 * still[:, 0].std()
    # the other axes carry their share of the two sources (the log's slopes)
    extra = moving - still
    for axis in (2, 4, 5):
        slope = np.linalg.lstsq(np.column_stack([extra[:, 0], extra[:, 1]]), extra[:, axis], rcond=None)[0]
        np.testing.assert_allclose(slope, [cfg.vibration_from_fx[axis], cfg.vibration_from_fy[axis]], atol=0.03)


def test_the_vibration_is_a_hump_near_its_frequency_and_leaves_the_other_draws_alone():
    from scipy.signal import welch

    cfg = quiet_bias(SimConfig().sensor)
    sensor = SensorModel(cfg, np.random.default_rng(5), 0.01)
    zero = np.zeros(6)
    moving = np.array([sensor.read(zero, 0.0, 0.5) for _ in range(60000)])
    quiet = SensorModel(cfg, np.random.default_rng(5), 0.01)
    still = np.array([quiet.read(zero, 0.0, 0.0) for _ in range(60000)])
    f, p = welch(moving[:, 0] - still[:, 0], fs=100, nperseg=128)
    assert 8.0 <= f[np.argmax(p)] <= 14.0
    assert p[(f >= 6) & (f <= 20)].sum() > 0.6 * p.sum()  # most of it in 6–20 Hz (the real hump)
    # the rest noise is the same draw with and without motion (the vibration has its own stream),
    # and a sensor without vibration reads exactly what it read before the vibration existed
    off = SensorModel(dataclasses.replace(cfg, vibration_sd=(0.0, 0.0)), np.random.default_rng(5), 0.01)
    np.testing.assert_array_equal(np.array([off.read(zero, 0.0, 0.5) for _ in range(60000)]), still)


def test_motion_vibration_identification_recovers_a_known_speed_scale_and_excess():
    """Synthetic frames: the simulated sensor on a flange whose speed steps through 0–20 cm/s."""
    import polars as pl

    from pipeline.studies.identify_estimators import motion_vibration

    cfg = quiet_bias(SimConfig().sensor)
    parts = []
    speeds = [0.0, 0.0, 0.005, 0.01, 0.02, 0.04, 0.08, 0.15, 0.2]
    for k, speed in enumerate(speeds):
        ticks = _ticks(cfg, speed, seed=10 + k, seconds=60.0)
        n = len(ticks)
        t = np.arange(n) * TICK
        parts.append(_frames(t, ticks - cfg.offset, np.zeros(n), speed * t, np.zeros(n), trial_id=f"speed_{k}"))
    found = motion_vibration(pl.concat(parts))
    assert found.speed_scale_m_s == pytest.approx(cfg.vibration_speed_scale_m_s, rel=0.3)
    from pipeline.sim.sensor import vibration_sd_from_excess

    for i in (0, 1):
        assert vibration_sd_from_excess(cfg, found.excess[i], TICK / STEPS) == pytest.approx(cfg.vibration_sd[i], rel=0.1)
    assert found.from_fx[4] == pytest.approx(cfg.vibration_from_fx[4], abs=0.02)
    assert found.from_fy[5] == pytest.approx(cfg.vibration_from_fy[5], abs=0.02)


def test_a_moving_flange_makes_the_reading_rough_in_the_loop():
    """A short MuJoCo run: the lateral push that translates the board makes the 25 Hz Fx rough."""
    from conftest import LateralPush, sensor_for

    cfg = SimConfig()
    for vibration, expect_rough in (((0.0, 0.0), False), (cfg.sensor.vibration_sd, True)):
        c = dataclasses.replace(cfg, sensor=dataclasses.replace(cfg.sensor, vibration_sd=vibration))
        rec = run_loop(c, build_scene(c), (0.0, -0.3, 0.0), LateralPush(8.0), fixed_mode("translation"), "translation", sensor_for(c), 3.0)
        ticks = rec.wrench_raw[::STEPS]
        moving = np.hypot(*np.gradient(rec.pose[::STEPS, :2], TICK, axis=0).T) > 0.05
        r = _roughness(ticks[:, 0])[moving[1:-1]]
        assert moving.sum() > 30
        assert (r.std() > 0.7) == expect_rough, r.std()
