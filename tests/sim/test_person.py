"""The simulated partner's behaviours, each on a short run of the real loop.

MuJoCo, the admittance controller and the sensor are real; the robot's mode decides whether the
board can follow (held in translation mode it cannot turn), so the person meets a board that
does or does not move through physics only.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pipeline.sim import SimConfig, fixed_mode, simulate_trial, trial_spec
from pipeline.sim.campaign import TICK_HZ
from pipeline.sim.path import Attempt, min_jerk, min_jerk_inverse
from pipeline.sim.person import Person, draw_subject

SEED = 20161216


def config(**person) -> SimConfig:
    cfg = SimConfig()
    cfg = dataclasses.replace(cfg, sensor=dataclasses.replace(cfg.sensor, kind="perfect"))
    return dataclasses.replace(cfg, person=dataclasses.replace(cfg.person, **person))


def human_force(trial) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and horizontal magnitude (N) of the hand's force."""
    h = trial.human_wrench
    return h.t_ns / 1e9, np.hypot(h.force[:, 0], h.force[:, 1])


def attempt_start(trial) -> float:
    """First time the intent leaves rest (s)."""
    labels = trial.intent
    return next(t / 1e9 for t, v in zip(labels.t_ns, labels.values) if v != "rest")


def test_min_jerk_inverse_round_trips():
    for tau in (0.0, 0.05, 0.3, 0.5, 0.77, 1.0):
        assert min_jerk_inverse(min_jerk(tau)) == pytest.approx(tau, abs=1e-9)


def test_a_board_that_cannot_follow_is_given_up_only_after_the_patience():
    """Rotation intended, robot held in translation mode (Tz := 0): the board never turns."""
    cfg = config(patience_s=(8.0, 8.0), retry_after_s=(2.0, 2.0), relax_s=(0.5, 0.5))
    spec = trial_spec("eval_rotation", "eval_rotation_00", cfg, SEED)
    trial = simulate_trial(spec, cfg, SEED, fixed_mode("translation"))
    assert trial.metadata["end_reason"] == "patience"
    start = attempt_start(trial)
    # the intent label ends when the person gives up: patience after the last progress (none here,
    # beyond the first tolerance the board creeps), so between 8 s and 8 s + the creep's share
    end = next(t / 1e9 for t, v in zip(trial.intent.t_ns, trial.intent.values) if t / 1e9 > start and v == "rest")
    assert 8.0 <= end - start <= 8.0 + 2.5, end - start
    # it relaxed and retried in between: every 2 s without progress, for 0.5 s
    assert int(trial.metadata["retries"]) >= 2


def test_effort_escalates_while_the_board_does_not_follow_and_saturates():
    """A robot that holds the board still; a soft arm, so the hand force is set by how far the
    person lets the hand get ahead of the board, which grows with the effort up to its cap."""
    cfg = SimConfig()
    subject = dataclasses.replace(
        draw_subject("s01", SEED, cfg.person),
        stiffness=150.0,
        max_force=500.0,
        patience=9.0,
        retry_after=20.0,
        effort_rate=0.6,
        effort_cap=2.0,
        correction_sd=0.0,
        submovement_depth=0.0,
    )
    attempt = Attempt("rotation", 1, "right", 0.34, 0.0)
    dt = 0.01
    person = Person(subject, [attempt], 0.5, cfg.board, cfg.protocol, np.random.default_rng(SEED), dt)
    forces, efforts = [], []
    for _ in range(int(10.0 / dt)):
        force, _tau, _intent = person.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        forces.append(math.hypot(force[0], force[1]))
        efforts.append(person._effort)
    f = np.asarray(forces)

    def mean(a, b):
        return f[int(a / dt) : int(b / dt)].mean()

    assert mean(3.0, 4.0) > 1.15 * mean(1.0, 2.0) and mean(6.0, 7.0) > mean(3.0, 4.0)  # harder and harder
    assert mean(8.0, 8.9) < 1.1 * mean(6.0, 7.0)  # saturating
    assert max(efforts) <= 2.0 and efforts[-1] == pytest.approx(efforts[int(9.5 / dt)])
    assert person.end_reasons == ["patience"] and person.retries == [0]


def test_relaxing_lets_go_of_the_board():
    cfg = config(patience_s=(7.0, 7.0), retry_after_s=(2.5, 2.5), relax_s=(0.8, 0.8))
    spec = trial_spec("eval_rotation", "eval_rotation_00", cfg, SEED)
    trial = simulate_trial(spec, cfg, SEED, fixed_mode("translation"))
    t, f = human_force(trial)
    start = attempt_start(trial)
    pushing = f[(t > start + 1.5) & (t < start + 2.3)]
    # the first retry starts once 2.5 s have passed without progress after the last bit of it
    relaxed = [f[(t > a + 0.2) & (t < a + 0.7)].mean() for a in np.arange(start + 2.5, start + 6.0, 0.1)]
    assert min(relaxed) < 0.35 * pushing.mean()


def test_a_person_who_needed_a_harder_push_starts_the_next_attempt_harder():
    """The board follows only in the right mode; a hook switches to it when the push gets hard (as a
    switching function would): the first attempt escalates until it does, the second starts there."""
    cfg = config(learning=(0.5, 0.5))

    class SwitchWhenHard:
        name = "switch-when-hard"
        records_prediction = False

        def __init__(self, threshold_n: float):
            self.threshold = threshold_n
            self.mode = "rotation"
            self.quiet_s = 0.0

        def __call__(self, t_s, wrench_raw, current, joint7):
            force = math.hypot(wrench_raw[0] - cfg.sensor.offset[0], wrench_raw[1] - cfg.sensor.offset[1])
            self.quiet_s = self.quiet_s + 1 / TICK_HZ if force < 0.5 else 0.0
            if force > self.threshold:
                self.mode = "translation"
            elif self.quiet_s >= 0.8:  # the person let go: back to the initial mode
                self.mode = "rotation"
            return self.mode

    spec = trial_spec("train_translation", "train_translation_01", cfg, SEED)  # translation attempts
    assert spec.attempts[0].path == "translation"
    spec = dataclasses.replace(spec, attempts=spec.attempts[:2])
    trial = simulate_trial(spec, cfg, SEED, SwitchWhenHard(12.0))
    efforts = [float(e) for e in trial.metadata["start_effort"].split(",")]
    assert efforts[0] == 1.0
    assert efforts[1] > 1.05
    assert trial.metadata["end_reason"].split(",")[1] == "path_done"


class _SwitchByForce:
    """A hysteresis switch on the calibrated horizontal force, as the switching function has it
    (translation above ``high``, rotation again below ``low``); the board follows through physics."""

    name = "switch-by-force"
    records_prediction = False

    def __init__(self, cfg: SimConfig, low_n: float, high_n: float):
        self.offset = cfg.sensor.offset
        self.low, self.high = low_n, high_n
        self.mode = "rotation"

    def __call__(self, t_s, wrench_raw, current, joint7):
        force = math.hypot(wrench_raw[0] - self.offset[0], wrench_raw[1] - self.offset[1])
        if force > self.high:
            self.mode = "translation"
        elif force < self.low:
            self.mode = "rotation"
        return self.mode


def test_a_turn_that_slid_when_pushed_harder_is_pushed_less_hard_afterwards():
    """The board turns while the push stays under 11 N and slides above it: after the grip slid, the
    person keeps under the hardest push that turned the board (which can be a gentle one: the one
    felt before the push outgrew it), and the turn gets done."""
    cfg = config(patience_s=(60.0, 60.0))
    spec = trial_spec("eval_rotation", "eval_rotation_00", cfg, SEED)
    trial = simulate_trial(spec, cfg, SEED, _SwitchByForce(cfg, 6.0, 11.0))
    assert trial.metadata["end_reason"] == "path_done"
    learned = dict(item.split(":") for item in trial.metadata["force_ceiling"].split(","))
    assert set(learned) == {"rotation"}
    ceiling = float(learned["rotation"])
    assert 0.0 < ceiling < 11.0  # the hardest push that turned it was under the switch
    t, f = human_force(trial)
    over = np.flatnonzero(f > ceiling + 0.2)  # tremor rides on top of the clamped push
    assert over.size and f[over[-1] + 1 :].size > 200  # pushed harder before learning, then not again
    labels = trial.intent
    end = next(t_ns / 1e9 for t_ns, v in zip(labels.t_ns[::-1], labels.values[::-1]) if v == "rotation")
    assert end - attempt_start(trial) < 60.0


@pytest.mark.parametrize("mode", ["rotation", "translation"])
def test_a_robot_held_in_one_mode_teaches_no_ceiling(mode):
    """Held in rotation mode the grip never slides; held in translation mode the board never turns,
    so no push has worked to keep under: the person pushes as before (the training campaigns)."""
    cfg = config(patience_s=(8.0, 8.0))
    trial = simulate_trial(trial_spec("eval_rotation", "eval_rotation_00", cfg, SEED), cfg, SEED, fixed_mode(mode))
    assert trial.metadata["force_ceiling"] == ""


def test_sub_movements_modulate_the_force_smoothly():
    """With the intermittent corrections the hand force varies more within a second, and smoothly."""

    def residual(trial):
        h = trial.human_wrench
        step = round(1e9 / TICK_HZ)
        keep = (h.t_ns % step) == 0
        force = h.force[keep, 1]  # sideways, 25 Hz
        t = h.t_ns[keep] / 1e9
        start = attempt_start(trial)
        force = force[(t > start + 1.0) & (t < start + 6.0)]
        trend = np.convolve(force, np.ones(25) / 25, mode="same")[12:-12]
        r = force[12:-12] - trend
        return r.std(), np.corrcoef(r[1:], r[:-1])[0, 1]

    spec = trial_spec("eval_rotation", "eval_rotation_00", config(), SEED)
    modulated = simulate_trial(spec, config(), SEED, fixed_mode("rotation"))
    plain_cfg = config(submovement_depth=(0.0, 0.0), correction_sd_m=(0.0, 0.0))
    plain = simulate_trial(trial_spec("eval_rotation", "eval_rotation_00", plain_cfg, SEED), plain_cfg, SEED, fixed_mode("rotation"))
    sd_mod, ac_mod = residual(modulated)
    sd_plain, _ = residual(plain)
    assert sd_mod > 1.5 * sd_plain
    assert ac_mod > 0.6  # 1-3 Hz at 25 Hz: neighbouring ticks are alike


def test_in_rotation_mode_the_grip_stays_near_where_it_is():
    """Fig. 30's question (the simulated R drifted ~16 cm while the thesis' R did not move): held
    in rotation mode, Fy is masked and the push along the board is mostly inside the ±3 N dead zone
    once the sensor's residual is counted (the hand pushes towards the grip as it turns the board,
    the calibration leaves +2.9 N), so R moves by centimetres, not decimetres (the thesis' did not move: the simulated push
    still peaks beyond the dead zone now and then); the rest of Fig. 30's drift comes from ticks the
    recognizer spends in translation or impedance mode."""
    cfg = SimConfig()  # the model sensor: its residual is part of what the controller sees
    for trial_id in ("eval_rotation_00", "eval_rotation_01"):
        trial = simulate_trial(trial_spec("eval_rotation", trial_id, cfg, SEED), cfg, SEED, fixed_mode("rotation"))
        assert trial.metadata["end_reason"] == "path_done"
        position, yaw = trial.pose.position[:, :2], trial.pose.yaw()
        assert np.hypot(*(position - position[0]).T).max() < 0.12
        assert abs(yaw[-1] - yaw[0]) == pytest.approx(math.pi, abs=0.15)
        fx = trial.wrench.force[:, 0] - cfg.sensor.offset[0]  # calibrated, as the controller has it
        labels = trial.intent
        now = np.searchsorted(labels.t_ns, trial.wrench.t_ns, side="right") - 1
        turning = np.array(labels.values)[np.maximum(now, 0)] == "rotation"
        assert turning.sum() > 500 and abs(np.median(fx[turning])) < cfg.robot.dead_zone_n


def test_a_board_pulled_along_itself_while_translating_is_held_near_the_path():
    """The grasp pulls the board towards the person (with the sensor's residual beyond the ±3 N dead
    zone, and Fx is not masked in translation mode); the hand holds it where the path runs, so R stays
    well inside the workspace instead of drifting to its edge, and every attempt gets there."""
    cfg = SimConfig()
    spec = trial_spec("train_translation", "train_translation_01", cfg, SEED)
    trial = simulate_trial(spec, cfg, SEED, fixed_mode("translation"))
    assert set(trial.metadata["end_reason"].split(",")) == {"path_done"}
    along = trial.pose.position[:, 0]  # yaw stays 0: the board's own axis is x
    assert np.abs(along - along[0]).max() < 0.5 * cfg.robot.workspace_x[1]


def _quiet_subject(cfg: SimConfig, **changes):
    """The subject with every random modulation off, so two persons differ only by ``changes``."""
    return dataclasses.replace(
        draw_subject("s01", SEED, cfg.person),
        max_force=500.0,
        correction_sd=0.0,
        submovement_depth=0.0,
        tremor_base=0.0,
        tremor_gain=0.0,
        lift_sway=0.0,
        **changes,
    )


def _steps(subject, path: str, seconds: float, cfg: SimConfig) -> np.ndarray:
    """(force x, y, z) of each 10 ms step, the board held still at the origin (yaw 0)."""
    person = Person(
        subject,
        [Attempt(path, 1, "right", 0.3 if path == "rotation" else 0.15, 0.0)],
        0.5,
        cfg.board,
        cfg.protocol,
        np.random.default_rng(SEED),
        0.01,
    )
    return np.array([person.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[0] for _ in range(int(seconds / 0.01))])


def test_turning_the_board_the_hand_pushes_towards_the_grip_with_its_sideways_force():
    """Board along +x from R (yaw 0): along the board is x, sideways is y."""
    cfg = SimConfig()
    plain = _steps(_quiet_subject(cfg, rotation_inward_share=0.0, moving_pull=0.0), "rotation", 2.0, cfg)
    grasp = _steps(_quiet_subject(cfg, rotation_inward_share=0.6, moving_pull=0.0), "rotation", 2.0, cfg)
    late = slice(150, None)  # faded in (0.3 s time constant) after 1.5 s
    np.testing.assert_allclose(grasp[late, 1], plain[late, 1])  # the sideways push is the same
    np.testing.assert_allclose(grasp[late, 0] - plain[late, 0], -0.6 * np.abs(plain[late, 1]), rtol=0.01)
    assert np.abs(plain[late, 1]).min() > 1.0  # there is a sideways push to follow


def test_moving_the_board_the_hand_keeps_it_taut_lifts_more_and_translating_more_still():
    cfg = SimConfig()
    late = slice(150, None)
    for path in ("rotation", "translation"):
        plain = _steps(
            _quiet_subject(cfg, rotation_inward_share=0.0, moving_pull=0.0, translation_lift=0.0, moving_lift=0.0), path, 2.0, cfg
        )
        grasp = _steps(
            _quiet_subject(cfg, rotation_inward_share=0.0, moving_pull=1.0, translation_lift=2.0, moving_lift=0.5), path, 2.0, cfg
        )
        np.testing.assert_allclose(grasp[late, 0] - plain[late, 0], 1.0, rtol=0.01)  # towards the person
        # vertical: the extra lift while moving, more while translating, plus the forearm's share of the pull
        expected = 0.5 + (2.0 if path == "translation" else 0.0) + draw_subject("s01", SEED, cfg.person).forearm_slope * 1.0
        np.testing.assert_allclose(grasp[late, 2] - plain[late, 2], expected, atol=0.02, err_msg=path)
    # holding the board still, no extra lift: a person with no attempts only rests
    resting = [
        Person(_quiet_subject(cfg, moving_lift=lift), [], 2.0, cfg.board, cfg.protocol, np.random.default_rng(SEED), 0.01)
        for lift in (0.0, 0.5)
    ]
    vertical = [[p.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[0][2] for _ in range(150)] for p in resting]
    assert vertical[0] == vertical[1]


def test_while_moving_the_carried_weight_sways_slowly_as_the_real_log_shows():
    """The kuka2016 log's Ty, translating, keeps growing in window rms from 0.16 s to 3 s (docs/calibration.md):
    the hand's vertical force wanders on a second's scale and by about a fifth of the weight it carries."""
    cfg = SimConfig()
    subject = dataclasses.replace(
        draw_subject("s01", SEED, cfg.person),
        max_force=500.0,
        correction_sd=0.0,
        submovement_depth=0.0,
        tremor_base=0.0,
        tremor_gain=0.0,
        forearm_slope=0.0,
    )
    person = Person(
        subject,
        [Attempt("translation", 1, "right", 0.15, 0.0, patience_s=1e3)],
        0.5,
        cfg.board,
        cfg.protocol,
        np.random.default_rng(SEED),
        0.01,
    )
    lift = np.array([person.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[0][2] for _ in range(6000)])[100:]
    carried = subject.weight_share * cfg.board.mass_kg * 9.81
    assert lift.std() > 0.1 * carried  # 0.127; 0.4 s and (0.05, 0.12) gave 0.064
    assert np.corrcoef(lift[:-100], lift[100:])[0, 1] > 0.3  # a second apart: 0.39; 0.4 s gave -0.003


def test_subject_draws_are_seeded_and_within_their_ranges():
    cfg = SimConfig().person
    a, b = draw_subject("s01", SEED, cfg), draw_subject("s01", SEED, cfg)
    assert a == b
    assert draw_subject("s02", SEED, cfg) != a
    for name, field in (
        ("patience", "patience_s"),
        ("retry_after", "retry_after_s"),
        ("effort_cap", "effort_cap"),
        ("learning", "learning"),
        ("submovement_hz", "submovement_hz"),
    ):
        low, high = getattr(cfg, field)
        assert low <= getattr(a, name) <= high
    # well above the 2016 run times (6-12 s), as real people finished every trial
    assert a.patience > 12.0


def test_person_without_attempts_rests_and_finishes():
    cfg = SimConfig()
    subject = draw_subject("s01", SEED, cfg.person)
    person = Person(subject, [], 0.05, cfg.board, cfg.protocol, np.random.default_rng(0), 0.01)
    for _ in range(10):
        force, tau, intent = person.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        assert intent == "rest"
    assert person.finished


def _held_board_force(attempt: Attempt, cfg: SimConfig, seconds: float = 2.0) -> np.ndarray:
    """|hand force| (horizontal) of each step, the board held still; a stiff arm that does not escalate."""
    subject = dataclasses.replace(_quiet_subject(cfg, stiffness=2000.0, effort_rate=0.0), max_force=15.0, stall_extra=10.0)
    person = Person(subject, [attempt], 0.5, cfg.board, cfg.protocol, np.random.default_rng(SEED), 0.01)
    forces = [person.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[0] for _ in range(int(seconds / 0.01))]
    return np.hypot(*np.array(forces)[:, :2].T)


def test_asked_to_go_fast_the_person_pushes_harder_in_proportion():
    """The cap is the subject's at their own speed (Table 21's self-selected mean); an attempt asked to
    go at twice that may push twice as hard, one at their own speed or slower keeps the subject's cap."""
    cfg = SimConfig()
    own = cfg.protocol.speed_rotation[0]
    fast = _held_board_force(Attempt("rotation", 1, "right", 2 * own, 0.0, setting="fast"), cfg)
    self_selected = _held_board_force(Attempt("rotation", 1, "right", 2 * own, 0.0), cfg)
    slow = _held_board_force(Attempt("translation", 1, "right", 0.5 * cfg.protocol.speed_translation[0], 0.0, setting="slow"), cfg, 4.0)
    assert self_selected.max() == pytest.approx(15.0, abs=0.2)
    assert fast.max() == pytest.approx(30.0, abs=0.4)
    assert slow.max() == pytest.approx(15.0, abs=0.2)


def test_a_fast_rotation_comes_out_near_table_21():
    """Table 21: 0.76 ± 0.04 rad/s, asked for; the robot held in rotation mode (as in section 4.5's
    fast-rotation trials). A subject whose cap at their own speed is 17 N (the default run's person's):
    kept at that cap while asked to go fast, the board made ~0.5 rad/s."""
    cfg = config(max_force_n=(17.0, 17.0))
    speeds = []
    for trial_id in ("fast_rotation_00", "fast_rotation_01"):
        trial = simulate_trial(trial_spec("fast_rotation", trial_id, cfg, SEED), cfg, SEED, fixed_mode("rotation"))
        assert trial.metadata["end_reason"] == "path_done"
        labels, t = trial.intent, trial.pose.t_ns
        now = np.array(labels.values)[np.searchsorted(labels.t_ns, t, side="right") - 1]
        moving = np.flatnonzero(now != "rest")
        yaw = trial.pose.yaw()
        speeds.append(abs(yaw[moving[-1]] - yaw[moving[0]]) / ((t[moving[-1]] - t[moving[0]]) / 1e9))
    assert np.mean(speeds) > 0.8 * 0.76, speeds
