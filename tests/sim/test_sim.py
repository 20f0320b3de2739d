"""Checks of the MuJoCo testbed: statics, dead zone, modes, damping, determinism,
intent labels against the person's phases, and the recognizer hook with fixed modes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pipeline.core.errors import ConfigError
from pipeline.sim import CAMPAIGNS, SimConfig, campaign_trial_ids, fixed_mode, run_loop, sim_config_from_dict, simulate_trial, trial_spec
from pipeline.sim.controller import AdmittanceController, dead_zone
from pipeline.sim.path import IntendedPath, min_jerk
from pipeline.sim.person import stable_hash
from pipeline.sim.scene import build_scene
from pipeline.sim.sensor import ty_bias
from pipeline.core.trial import METADATA_KEYS

from conftest import Hold, LateralPush, sensor_for

G = 9.81


@pytest.fixture(scope="module")
def cfg() -> SimConfig:
    return SimConfig()


@pytest.fixture(scope="module")
def perfect(cfg) -> SimConfig:
    return dataclasses.replace(cfg, sensor=dataclasses.replace(cfg.sensor, kind="perfect"))


@pytest.fixture(scope="module")
def seed(request) -> int:
    value = 20160704
    print(f"random seed of test_sim: {value}")
    return value


def same_labels(a, b) -> bool:
    return a.values == b.values and np.array_equal(a.t_ns, b.t_ns)


# ----------------------------------------------------------------------------- statics


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.0])
@pytest.mark.parametrize("lift_share", [0.0, 0.4])
def test_static_hanging_board_wrench_is_its_share_of_weight_and_moment(perfect, yaw, lift_share):
    b = perfect.board
    weight = b.mass_kg * G
    lift = lift_share * weight
    rec = run_loop(
        perfect, build_scene(perfect), (0.1, -0.2, yaw), Hold(lift), fixed_mode("impedance"), "impedance", sensor_for(perfect), 1.0
    )
    # robot convention: the board pulls the flange down (−z) and tips it about +y (flange frame)
    expected = [0.0, 0.0, -(weight - lift), 0.0, weight * b.length_m / 2 - lift * b.length_m, 0.0]
    np.testing.assert_allclose(rec.wrench_raw[-1] - perfect.sensor.offset, expected, atol=2e-3)
    np.testing.assert_allclose(rec.pose[-1], [0.1, -0.2, yaw], atol=1e-6)


def test_sensor_offsets_are_undone_by_the_kuka2016_calibration(cfg):
    scene = build_scene(cfg)
    calibrated = np.vstack(
        [
            run_loop(
                cfg, scene, (0.0, 0.0, 0.0), None, fixed_mode("translation"), "translation", sensor_for(cfg, noise_seed), 20.0
            ).wrench_raw[:, :3]
            for noise_seed in range(4)
        ]
    ) + [cfg.robot.calibration_fx, cfg.robot.calibration_fy, cfg.robot.calibration_fz]
    weight = cfg.board.mass_kg * G
    mean = calibrated.mean(axis=0) - cfg.sensor.residual[:3]  # all but what the real calibration left too
    # 4 × 20 s of a drift with sd ≈ 2 N and τ = 10 s: the mean's standard error is ≈ 0.8 N.
    assert abs(mean[0]) < 2.5 and abs(mean[1]) < 2.5 and abs(mean[2] + weight) < 2.5, mean
    sd = calibrated[:, :2].std(axis=0)
    assert np.all((sd > 0.5) & (sd < 3.5)), sd  # "about ±3 N at rest"


def test_ty_bias_is_the_inverse_of_the_running2hmms_correction():
    def corrected(ty, j7):  # kuka2016 README, Running2HMMs
        if j7 > 0:
            return ty - 0.8 * j7
        if -1.3 < j7 < 0:
            return ty - 0.3 * j7
        return ty + 0.3 * j7 + 0.6

    for j7 in (-2.5, -1.31, -1.0, -0.2, 0.3, 1.7):
        assert corrected(0.7 + ty_bias(j7), j7) == pytest.approx(0.7)


# ----------------------------------------------------------------------------- the controller


def test_dead_zone_and_modes():
    assert dead_zone(2.9, 3.0) == 0.0 and dead_zone(5.0, 3.0) == 2.0 and dead_zone(-4.0, 3.0) == -1.0
    robot = SimConfig().robot
    cal = (-robot.calibration_fx, -robot.calibration_fy, 0.0)
    for mode, moves in (("impedance", (True, True)), ("rotation", (False, True)), ("translation", (True, False))):
        ctl = AdmittanceController(robot)
        dest = ctl.step([cal[0], cal[1] + 8.0, 0.0, 0.0, 0.0, 2.0], mode, 0.0, 0.0, 0.0)
        assert (abs(dest[1]) > 0, abs(dest[2]) > 0) == moves, mode
    with pytest.raises(ValueError, match="mode"):
        AdmittanceController(robot).step([0.0] * 6, "wobble", 0.0, 0.0, 0.0)


def test_the_workspace_edge_stops_only_the_axis_that_left_it():
    """At the x edge (board along x, yaw 0), pulled further along x and pushed sideways: x stays at the
    edge and its velocity is zeroed; the sideways push still moves the flange in y."""
    robot = SimConfig().robot
    x_edge = robot.workspace_x[1]
    push = [-robot.calibration_fx + 6.0, -robot.calibration_fy + 8.0, 0.0, 0.0, 0.0, 0.0]
    ctl = AdmittanceController(robot)
    dest = [ctl.step(push, "impedance", x_edge, 0.0, 0.0) for _ in range(10)][-1]
    assert dest[0] == x_edge and ctl.vx == 0.0
    assert ctl.vy > 0.0 and dest[1] > 0.0
    # turned by a quarter, the flange's y points along base −x: at the −x edge the sideways velocity
    # is what stops, the velocity along the board goes on
    turned = AdmittanceController(robot)
    turned.step(push, "impedance", robot.workspace_x[0], 0.0, math.pi / 2)
    assert turned.vy == pytest.approx(0.0, abs=1e-12) and turned.vx != 0.0


def test_dead_time_delays_each_step_but_not_the_admittance():
    """The servo's dead time: a push moves the destination only dead_time_s later, by the
    velocity the admittance had then; the yaw's own dead time is separate."""
    robot = SimConfig().robot
    push = [-robot.calibration_fx, -robot.calibration_fy + 8.0, 0.0, 0.0, 0.0, 2.0]
    servo = dataclasses.replace(SimConfig().servo, dead_time_s=0.05, dead_time_yaw_s=0.0)
    plain, delayed = AdmittanceController(robot), AdmittanceController(robot, servo)
    steps_plain = [plain.step(push, "impedance", 0.0, 0.0, 0.0) for _ in range(20)]
    steps_delayed = [delayed.step(push, "impedance", 0.0, 0.0, 0.0) for _ in range(20)]
    assert delayed.vy == pytest.approx(plain.vy)  # the law itself is not delayed
    assert all(d[1] == 0.0 for d in steps_delayed[:5])
    assert [d[1] for d in steps_delayed[5:]] == pytest.approx([d[1] for d in steps_plain[:15]])
    assert [d[2] for d in steps_delayed] == pytest.approx([d[2] for d in steps_plain])  # no yaw dead time
    started = AdmittanceController(robot, servo)
    started.set_velocity(0.0, 0.1, 0.0)  # a moving start: the steps under way move too
    assert started.step([-robot.calibration_fx, -robot.calibration_fy, 0, 0, 0, 0], "impedance", 0, 0, 0)[1] == pytest.approx(
        0.1 * started.dt
    )
    with pytest.raises(ConfigError, match="dead_time_s"):
        sim_config_from_dict({"servo": {"dead_time_s": 0.015}})


def test_no_person_robot_stays_put(cfg, perfect):
    for mode in ("impedance", "rotation", "translation"):
        rec = run_loop(perfect, build_scene(perfect), (0.0, 0.0, 0.5), None, fixed_mode(mode), mode, sensor_for(perfect), 5.0)
        np.testing.assert_allclose(rec.pose - rec.pose[0], 0.0, atol=1e-9)
    # Noise inside the dead zone on Fx, Fy (and none on Tz, which has no dead zone, Fig. 18) is
    # ignored. (With the identified rest noise of the real log, ~2 N slow drift against the ±3 N
    # dead zone and 0.7 N·m on Tz, an unheld robot does creep: that is what those numbers imply.)
    # (the calibration's residual, 2.9 N on Fx, is left out here: it would leave no room)
    quiet = dataclasses.replace(
        cfg,
        sensor=dataclasses.replace(
            cfg.sensor,
            residual=(0.0,) * 6,
            white_sd=(0.5, 0.5, 0.5, 0.05, 0.05, 0.0),
            smooth_sd=(0.0,) * 6,
            drift_sd=(0.2, 0.2, 0.2, 0.0, 0.0, 0.0),
        ),
    )
    for noise_seed in range(3):
        rec = run_loop(
            quiet, build_scene(quiet), (0.0, 0.0, 0.0), None, fixed_mode("impedance"), "impedance", sensor_for(quiet, noise_seed), 10.0
        )
        moved = np.abs(rec.pose - rec.pose[0]).max(axis=0)
        assert moved[0] < 1e-3 and moved[1] < 1e-3 and moved[2] < 1e-3, moved


def test_translation_mode_lateral_push_translates_without_yaw(perfect):
    rec = run_loop(
        perfect,
        build_scene(perfect),
        (0.0, -0.3, 0.0),
        LateralPush(8.0),
        fixed_mode("translation"),
        "translation",
        sensor_for(perfect),
        3.0,
    )
    moved = rec.pose[-1, 1] - rec.pose[0, 1]
    assert moved > 0.1
    # the servo's small deflection under the push's moment is taken over by the next destination
    # (measured pose + v·dt, as in the 2016 program): a creep of well under a degree
    assert np.abs(rec.pose[:, 2]).max() < 0.015
    assert np.abs(rec.pose[:, 0]).max() < 5e-3
    assert np.abs(rec.wrench_raw[-1, 5]) > 2.0  # the push's moment is there, the mode ignores it
    free = run_loop(
        perfect, build_scene(perfect), (0.0, -0.3, 0.0), LateralPush(8.0), fixed_mode("impedance"), "impedance", sensor_for(perfect), 3.0
    )
    assert abs(free.pose[-1, 2]) > 20 * np.abs(rec.pose[:, 2]).max()  # impedance mode turns the board


def test_rotation_mode_rotates_purely_about_the_grip(perfect):
    rec = run_loop(
        perfect, build_scene(perfect), (0.0, 0.0, -1.0), LateralPush(6.0), fixed_mode("rotation"), "rotation", sensor_for(perfect), 3.0
    )
    assert rec.pose[-1, 2] - rec.pose[0, 2] > 0.3
    assert np.abs(rec.pose[:, :2] - rec.pose[0, :2]).max() < 5e-3  # R stays (it is the pivot)


def test_no_person_moving_board_comes_to_rest(perfect):
    scene = build_scene(perfect)
    rec = run_loop(
        perfect,
        scene,
        (0.0, 0.0, 0.0),
        None,
        fixed_mode("impedance"),
        "impedance",
        sensor_for(perfect),
        6.0,
        initial_velocity=(0.4, -0.3, 0.8),
    )
    velocity = np.diff(rec.pose, axis=0) * perfect.robot.control_hz
    assert np.abs(velocity[:10]).max() > 0.01  # it did move
    np.testing.assert_allclose(velocity[-50:], 0.0, atol=1e-4)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    assert speed[-100:].max() < 0.05 * speed[:10].max()


# ----------------------------------------------------------------------------- the person and protocol


def test_min_jerk_profile():
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and min_jerk(0.5) == pytest.approx(0.5)
    assert min_jerk(-1) == 0.0 and min_jerk(2) == 1.0


def test_stable_hash_is_fixed():
    # pinned: the seeds of every campaign rest on it (Python's hash() changes per process)
    assert stable_hash("eval_rotation_00") == 0x7DF2C9FBDA617284


def test_campaign_trial_ids(cfg):
    assert len(campaign_trial_ids("eval_combined", cfg)) == 10
    assert len(campaign_trial_ids("train_rotation", cfg)) == 2 * cfg.protocol.train_trials_per_intent
    assert set(CAMPAIGNS) >= {
        "train_impedance",
        "train_rotation",
        "train_translation",
        "eval_rotation",
        "eval_translation",
        "eval_combined",
        "fast_rotation",
        "slow_translation",
    }
    with pytest.raises(ConfigError, match="campaign"):
        campaign_trial_ids("nope", cfg)


def test_campaign_sizes_are_config():
    sized = sim_config_from_dict(
        {"protocol": {"eval_trials": 6, "fixed_trials": 4, "train_trials_per_intent": 3, "subjects": ["a", "b", "c"]}}
    )
    assert len(campaign_trial_ids("eval_rotation", sized)) == 6
    assert campaign_trial_ids("fast_rotation", sized) == [f"fast_rotation_{k:02d}" for k in range(4)]
    assert len(campaign_trial_ids("slow_translation", sized)) == 4
    assert len(campaign_trial_ids("train_impedance", sized)) == 6
    # Trials go to the subjects in turn.
    assert [trial_spec("eval_rotation", f"eval_rotation_{k:02d}", sized, 1).subject for k in range(6)] == list("abcabc")
    for bad, key in (
        ({"fixed_trials": 3}, "protocol.fixed_trials"),
        ({"train_trials_per_intent": 0}, "protocol.train_trials_per_intent"),
        ({"subjects": ["a", "a"]}, "protocol.subjects"),
    ):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            sim_config_from_dict({"protocol": bad})


def test_determinism_and_seed_dependence(cfg, seed):
    spec = trial_spec("fast_rotation", "fast_rotation_03", cfg, seed)
    a = simulate_trial(spec, cfg, seed)
    b = simulate_trial(spec, cfg, seed)
    np.testing.assert_array_equal(a.wrench.force, b.wrench.force)
    np.testing.assert_array_equal(a.pose.position, b.pose.position)
    assert same_labels(a.intent, b.intent) and same_labels(a.mode, b.mode) and a.metadata == b.metadata
    other = simulate_trial(trial_spec("fast_rotation", "fast_rotation_03", cfg, seed + 1), cfg, seed + 1)
    assert not np.array_equal(a.wrench.force[:100], other.wrench.force[:100])


def test_intent_labels_line_up_with_the_persons_phases(perfect, seed):
    cfg = perfect  # a quiet sensor, so that "the board rests" below is not sensor creep
    for campaign, trial_id, labels in (
        ("eval_combined", "eval_combined_00", ["rest", "translation", "rotation", "rest"]),
        ("eval_combined", "eval_combined_01", ["rest", "rotation", "translation", "rest"]),
        ("slow_translation", "slow_translation_00", ["rest", "translation", "rest"]),
    ):
        spec = trial_spec(campaign, trial_id, cfg, seed)
        hook = fixed_mode("translation") if campaign == "slow_translation" else fixed_mode("impedance")
        trial = simulate_trial(spec, cfg, seed, hook)
        intent = trial.intent
        assert intent.t_ns[0] == 0
        if trial.metadata["end_reason"] == "path_done":
            assert list(intent.values) == labels
        else:  # given up: the labels stop early but keep their order
            assert list(intent.values) == labels[: len(intent.values) - 1] + ["rest"]
        onset = intent.t_ns[1] / 1e9
        assert onset == pytest.approx(spec.attempts[0].pause_before_s, abs=0.011)
        t = trial.pose.t_ns / 1e9
        yaw = trial.pose.yaw()
        still = (t < onset) | (t > intent.t_ns[-1] / 1e9 + 1.5)  # the board settles within 1.5 s of the hold
        moving = np.hypot(*np.diff(trial.pose.position[:, :2], axis=0).T) * 100 + np.abs(np.diff(yaw)) * 100
        assert moving[still[1:]].max() < 0.02  # the board rests while the intent is rest
        assert moving[~still[1:]].max() > 0.05


def test_training_trial_has_one_labelled_interval_per_attempt(cfg, seed):
    small = dataclasses.replace(cfg, protocol=dataclasses.replace(cfg.protocol, train_attempts_per_trial=2))
    for trial_id, intent in (("train_rotation_00", "rotation"), ("train_rotation_01", "translation")):
        trial = simulate_trial(trial_spec("train_rotation", trial_id, small, seed), small, seed)
        assert list(trial.intent.values) == ["rest", intent, "rest", intent, "rest"]
        assert trial.mode.values == ("rotation",)
        assert trial.metadata["condition"] == "rotation"
        assert len(trial.metadata["end_reason"].split(",")) == 2


def test_recognizer_hook_is_called_every_tick_with_the_raw_sample(cfg, seed):
    calls = []

    def switching(t_s, wrench_raw, mode, joint7):
        calls.append((t_s, wrench_raw.copy(), mode))
        return "translation" if t_s >= 2.0 else "rotation"

    switching.name = "switch_at_2s"
    spec = trial_spec("eval_translation", "eval_translation_00", cfg, seed)
    trial = simulate_trial(spec, cfg, seed, switching)
    times = np.array([c[0] for c in calls])
    np.testing.assert_allclose(np.diff(times), 0.04, atol=1e-12)
    assert times[0] == 0.0 and calls[0][2] == "impedance" and calls[1][2] == "rotation"
    assert all(c[1].shape == (6,) for c in calls)
    k = 50  # the tick at 2.0 s sees the 100 Hz sample at 2.0 s
    raw = np.hstack([trial.wrench.force[4 * k], trial.wrench.torque[4 * k]])
    np.testing.assert_array_equal(calls[k][1], raw)
    assert trial.mode.values == ("rotation", "translation")
    assert trial.mode.t_ns.tolist() == [0, 2_000_000_000]
    assert trial.predicted["switch_at_2s"].values == ("rotation", "translation")
    assert trial.metadata["condition"] == "closed_loop" and trial.metadata["recognizer"] == "switch_at_2s"
    # a fixed mode leaves no prediction topic and the mode in force as the condition's
    held = simulate_trial(trial_spec("fast_rotation", "fast_rotation_00", cfg, seed), cfg, seed)
    assert held.predicted == {} and held.mode.values == ("rotation",)

    def bad(t_s, wrench_raw, mode, joint7):
        return "sideways"

    with pytest.raises(ValueError, match="sideways"):
        simulate_trial(spec, cfg, seed, bad)


def test_progress_along_the_path_counts_what_the_board_did_of_each_segment():
    lever = 0.5
    # COMBINED forward: 0.6 m sideways (+y at yaw 0), then a quarter turn about the grip
    path = IntendedPath([("translation", 0.6), ("rotation", math.pi / 2)], 0.0, 0.0, 0.0, lever, 10.0)
    assert path.total == pytest.approx(0.6 + lever * math.pi / 2)
    # the grip carried sideways counts, one moved along the board does not
    assert path.progress(0.0, 0.25, 0.0, 0.3) == pytest.approx(0.25)
    assert path.progress(0.3, 0.0, 0.0, 0.3) == pytest.approx(0.0)
    # a turn is not a translation: it counts against it, and not yet for the rotation to come
    assert path.progress(0.0, 0.25, 0.2, 0.3, yaw_weight=0.5) == pytest.approx(0.25 - 0.5 * lever * 0.2)
    assert path.progress(0.0, 0.0, 0.4, 0.3) == pytest.approx(0.0)
    # in the rotation: the translation (clamped to its length) plus lever × turn
    assert path.progress(0.0, 0.7, 0.3, 0.7) == pytest.approx(0.6 + lever * 0.3)
    assert path.progress(0.0, 0.6, -0.3, 0.7) == pytest.approx(0.6)  # turned the wrong way: nothing
    # recentring the rotation on the grip where it is seen moves its centre, not its angles
    path.recenter(0.61, 0.05, 0.65)
    x, y, yaw, kind = path.at(1.0)
    assert kind == "rotation" and yaw == pytest.approx(math.pi / 2)
    assert (x, y) == pytest.approx((0.05, 0.65 + lever))
    assert path.at(0.0)[:2] == pytest.approx((lever, 0.0))  # the translation keeps its start


def test_the_last_segment_is_done_whatever_an_earlier_turn_fell_short_by():
    """COMBINED back: 135° back, then 60 cm. A turn left 0.34 rad short cannot be made up once the robot
    is in translation mode; the translation done, the path is done, though not by its total progress."""
    lever = 0.571
    path = IntendedPath([("rotation", -2.356), ("translation", -0.6)], 0.0, 0.3, 2.356, lever, 12.0)
    short = 0.34  # yaw at the end of the turn (planned 0)
    assert path.progress(0.0, -0.3, short, path.total) < path.total - 0.05  # the shortfall stays in the total
    assert path.last_segment_done(0.0, -0.3, short, 0.05)  # the grip has come the whole 60 cm
    assert not path.last_segment_done(0.0, 0.0, short, 0.05)  # halfway
    one = IntendedPath([("translation", 0.6)], 0.0, 0.0, 0.0, lever, 5.0)  # a single segment: the same as progress
    assert one.last_segment_done(0.0, 0.58, 0.0, 0.05) and not one.last_segment_done(0.0, 0.5, 0.0, 0.05)


def test_mode_changes_physics_only(perfect, seed):
    cfg = perfect
    """The same person and plan: the robot's mode changes the motion (through physics only)."""
    spec = trial_spec("eval_translation", "eval_translation_00", cfg, seed)
    right = simulate_trial(spec, cfg, seed, fixed_mode("translation"))
    wrong = simulate_trial(spec, cfg, seed, fixed_mode("rotation"))
    assert right.metadata["end_reason"] == "path_done"
    # held in the wrong mode the person gives up or gets there later (turning the board and
    # pushing it along, which rotation mode lets through; the pull that keeps the board taut helps)
    assert wrong.pose.t_ns[-1] > 1.2 * right.pose.t_ns[-1]
    assert abs(right.pose.position[-1, 1] - right.pose.position[0, 1]) > 0.5
    # held in rotation mode, R cannot go sideways to the board (Fy := 0); the board turns instead,
    # and the push along the board still moves R along it (Fx is not masked in rotation mode)
    position, yaw = wrong.pose.position[:, :2], wrong.pose.yaw()
    step, mid_yaw = np.diff(position, axis=0), 0.5 * (yaw[1:] + yaw[:-1])
    sideways = -step[:, 0] * np.sin(mid_yaw) + step[:, 1] * np.cos(mid_yaw)
    along = step[:, 0] * np.cos(mid_yaw) + step[:, 1] * np.sin(mid_yaw)
    assert np.abs(sideways).sum() < 0.02 * np.abs(along).sum() + 1e-3
    assert np.abs(yaw).max() > 0.1
    # what the grip gets sideways in the room, it gets by the board turning first and then being pushed
    # along itself: the board turns far, and the right mode's translation keeps its angle
    assert np.abs(yaw).max() > 0.5 and np.abs(right.pose.yaw()).max() < 0.1
    # the person's plan does not depend on the mode: the attempt starts at the same time
    assert right.intent.t_ns[1] == wrong.intent.t_ns[1]


# ----------------------------------------------------------------------------- config and files


def test_servo_executes_each_step_partly(perfect):
    """The 2016 command structure: the steady admittance speed is realized only in part."""
    admittance = (4.0 - perfect.robot.dead_zone_n) / perfect.robot.b_y  # eq. 18 at steady state
    for lag in (0.12, 0.2):
        config = dataclasses.replace(perfect, servo=dataclasses.replace(perfect.servo, lag_s=lag))
        rec = run_loop(
            config,
            build_scene(config),
            (0.0, -0.3, 0.0),
            LateralPush(4.0, start_s=0.0),
            fixed_mode("translation"),
            "translation",
            sensor_for(config),
            2.0,
        )
        speed = (rec.pose[-1, 1] - rec.pose[-51, 1]) * 2  # m/s over the last 0.5 s
        assert speed == pytest.approx((1 - math.exp(-0.01 / lag)) * admittance, rel=0.1), lag


def test_table2_admittance_without_servo_lag_is_unstable(perfect):
    """m_y = 0.5 kg is lighter than the 2 kg board the sensor also feels: without the servo's
    partial execution the loop diverges (section 3.2: the parameters "cannot be chosen too
    small in order to keep the system stable")."""
    config = dataclasses.replace(perfect, servo=dataclasses.replace(perfect.servo, lag_s=0.0))
    rec = run_loop(
        config,
        build_scene(config),
        (0.0, -0.3, 0.0),
        LateralPush(4.0, start_s=0.0),
        fixed_mode("translation"),
        "translation",
        sensor_for(config),
        1.0,
    )
    assert np.abs(rec.wrench_raw[:, 1] - perfect.sensor.offset[1]).max() > 50.0


def test_sim_config_from_dict(cfg):
    assert sim_config_from_dict({}) == cfg
    assert sim_config_from_dict(cfg.to_dict()) == cfg
    changed = sim_config_from_dict({"servo": {"lag_s": 0.05}, "sensor": {"kind": "perfect"}, "protocol": {"subjects": ["a", "b"]}})
    assert changed.servo.lag_s == 0.05 and changed.sensor.kind == "perfect" and changed.protocol.subjects == ("a", "b")
    assert changed.hash() != cfg.hash()
    for bad, field in (
        ({"servo": {"lag": 1}}, "sim.servo"),
        ({"robot": {"b_x": "x"}}, "sim.robot.b_x"),
        ({"sensor": {"white_sd": [1, 2]}}, "sim.sensor.white_sd"),
        ({"sensor": {"kind": "ideal"}}, "sim.sensor.kind"),
        ({"person": {"delay_s": [0.3, 0.1]}}, "sim.person.delay_s"),
    ):
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            sim_config_from_dict(bad)


def test_run_campaign_writes_mcap_trials(tmp_path, cfg, seed):
    mcap_trial = pytest.importorskip("pipeline.io.mcap_trial")
    from pipeline.sim import run_campaign

    small = dataclasses.replace(cfg, protocol=dataclasses.replace(cfg.protocol, eval_trials=2))
    ids = campaign_trial_ids("fast_rotation", small)
    paths = run_campaign("fast_rotation", tmp_path / "fast_rotation", small, seed, trial_ids=ids[:1])
    assert [p.name for p in paths] == ["fast_rotation_00.mcap"]
    back = mcap_trial.read_trial(paths[0])
    direct = simulate_trial(trial_spec("fast_rotation", ids[0], small, seed), small, seed)
    assert set(METADATA_KEYS) <= set(back.metadata) and back.metadata == direct.metadata
    np.testing.assert_array_equal(back.wrench.force, direct.wrench.force)
    np.testing.assert_array_equal(back.pose.position, direct.pose.position)
    assert same_labels(back.intent, direct.intent) and same_labels(back.mode, direct.mode)
    assert back.joints is not None and back.joints.names == ("J7",)
    assert back.human_wrench is not None and back.object_pose is not None
    again = run_campaign("fast_rotation", tmp_path / "again", small, seed, trial_ids=ids[:1])
    assert again[0].read_bytes() == paths[0].read_bytes()
    with pytest.raises(ConfigError, match="trial_ids"):
        run_campaign("fast_rotation", tmp_path, small, seed, trial_ids=["eval_rotation_00"])
