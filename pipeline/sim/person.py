"""The human partner: a one-handed grasp whose arm pulls the board's end H along an intended path.

A model, not a script of forces:
- the hand is a spring–damper around an equilibrium point that moves along the intended path
  with a minimum-jerk profile (Flash & Hogan, 1985); its force is saturated, the wrist adds a
  small saturated torque towards the intended orientation, and the hand carries a share of
  the board's weight (more while the board moves, more still while it translates);
- the person sees the board with a delay and waits for it: the equilibrium point advances
  more slowly, then stops, as the hand is stretched ahead of the perceived board end H; an
  attempt is given up when the board has not got on along the path (the grip's displacement on
  a translation, the board's turn on a rotation) for the subject's patience;
- physiological tremor (8–12 Hz narrow-band noise), growing with the hand force.
The person never sees labels or the robot's mode: only the board's pose.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.signal import lfilter

from pipeline.sim.config import BoardConfig, PersonConfig, ProtocolConfig
from pipeline.sim.path import Attempt, IntendedPath, min_jerk, min_jerk_inverse, plan_path

GRAVITY = 9.81
# A board that arrives turned by more than this from the planned angle is not "there" (~20°).
ANGLE_ACCEPTED_RAD = 0.35


def stable_hash(text: str) -> int:
    """64-bit hash of ``text`` that is the same in every process (unlike Python's ``hash``)."""
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


def seed_sequence(seed: int, name: str) -> np.random.SeedSequence:
    """The random stream of one named thing (a trial, a subject) under the config seed."""
    return np.random.SeedSequence([int(seed), stable_hash(name)])


@dataclass(frozen=True)
class Subject:
    """One person's parameters (units as in :class:`~pipeline.sim.config.PersonConfig`)."""

    subject_id: str
    stiffness: float
    damping: float
    max_force: float
    wrist_stiffness: float
    wrist_damping: float
    wrist_max: float
    delay: float
    tolerance: float
    stall_extra: float
    translation_yaw_weight: float
    patience: float
    weight_share: float
    tremor_hz: float
    tremor_base: float
    tremor_gain: float
    left_hand_scale: float
    speed_factor: float
    retry_after: float
    relax: float
    effort_rate: float
    effort_cap: float
    learning: float
    submovement_hz: float
    submovement_depth: float
    correction_sd: float
    forearm_slope: float
    submovement_bandwidth: float
    vertical_correction: float
    along_board_share: float
    lift_sway: float
    lift_sway_tau: float
    rotation_inward_share: float
    moving_pull: float
    translation_lift: float
    moving_lift: float


def draw_subject(subject_id: str, seed: int, cfg: PersonConfig) -> Subject:
    """A subject's parameters: from the seed and the subject id only."""
    rng = np.random.default_rng(seed_sequence(seed, f"subject:{subject_id}"))

    def u(r):
        return float(rng.uniform(r[0], r[1]))

    return Subject(
        subject_id=subject_id,
        stiffness=u(cfg.stiffness_n_m),
        damping=u(cfg.damping_n_s_m),
        max_force=u(cfg.max_force_n),
        wrist_stiffness=u(cfg.wrist_stiffness_nm_rad),
        wrist_damping=cfg.wrist_damping_nm_s_rad,
        wrist_max=u(cfg.wrist_max_nm),
        delay=u(cfg.delay_s),
        tolerance=u(cfg.tolerance_m),
        stall_extra=u(cfg.stall_extra_m),
        translation_yaw_weight=cfg.translation_yaw_weight,
        patience=u(cfg.patience_s),
        weight_share=u(cfg.weight_share),
        tremor_hz=u(cfg.tremor_hz),
        tremor_base=u(cfg.tremor_base_n),
        tremor_gain=u(cfg.tremor_gain),
        left_hand_scale=u(cfg.left_hand_scale),
        speed_factor=float(max(0.5, rng.normal(1.0, cfg.speed_factor_sd))),
        # drawn after the others, so that every earlier draw stays as it was
        retry_after=u(cfg.retry_after_s),
        relax=u(cfg.relax_s),
        effort_rate=u(cfg.effort_rate_per_s),
        effort_cap=u(cfg.effort_cap),
        learning=u(cfg.learning),
        submovement_hz=u(cfg.submovement_hz),
        submovement_depth=u(cfg.submovement_depth),
        correction_sd=u(cfg.correction_sd_m),
        forearm_slope=u(cfg.forearm_slope),
        submovement_bandwidth=cfg.submovement_bandwidth_hz,
        vertical_correction=cfg.vertical_correction_share,
        along_board_share=u(cfg.along_board_share),
        lift_sway=u(cfg.lift_sway),
        lift_sway_tau=cfg.lift_sway_tau_s,
        rotation_inward_share=u(cfg.rotation_inward_share),
        moving_pull=u(cfg.moving_pull_n),
        translation_lift=u(cfg.translation_lift_n),
        moving_lift=u(cfg.moving_lift_n),  # drawn last, so that every earlier draw stays as it was
    )


def trial_variant(subject: Subject, rng: np.random.Generator, jitter: float) -> Subject:
    """The subject on one trial day: stiffness, damping, delay, weight share vary a little."""

    def j():
        return float(np.clip(rng.normal(1.0, jitter), 1 - 3 * jitter, 1 + 3 * jitter))

    return replace(
        subject,
        stiffness=subject.stiffness * j(),
        damping=subject.damping * j(),
        delay=subject.delay * j(),
        weight_share=float(np.clip(subject.weight_share * j(), 0.0, 1.0)),
    )


def _narrow_band(hz: float, dt: float, bandwidth_hz: float = 2.0):
    """Narrow-band AR(2) around ``hz`` with unit stationary variance: (b, a) for ``lfilter``."""
    rho = math.exp(-math.pi * bandwidth_hz * dt)
    a1, a2 = 2 * rho * math.cos(2 * math.pi * hz * dt), -rho * rho
    var = (1 - a2) / ((1 + a2) * ((1 - a2) ** 2 - a1 * a1))  # stationary variance of the AR(2)
    return [1.0 / math.sqrt(var)], [1.0, -a1, -a2]


class _NoiseBank:
    """Rows of filtered white noise (one column per channel, ``lfilter`` coefficients ``b``, ``a``),
    drawn in chunks with the filter state carried over, so the draws are in a fixed order."""

    def __init__(self, rng: np.random.Generator, b, a, channels: int, warm_up: bool = True):
        self._rng = rng
        self._b, self._a = b, a
        self._channels = channels
        self._zi = np.zeros((len(a) - 1, channels))
        self._rows: list[list[float]] = []
        self._next = 0
        if warm_up:  # start stationary: run the filter in before the first row is used
            self._refill()
            self._refill()

    def _refill(self) -> None:
        noise = self._rng.standard_normal((1024, self._channels))
        rows, self._zi = lfilter(self._b, self._a, noise, axis=0, zi=self._zi)
        self._rows = rows.tolist()
        self._next = 0

    def row(self) -> list[float]:
        if self._next >= len(self._rows):
            self._refill()
        row = self._rows[self._next]
        self._next += 1
        return row


class Person:
    """Steps the person at the control rate; ``step`` returns the hand's action on the board.

    ``attempts`` run in order, each after its pause; the trial ends ``final_pause_s`` after the
    last one (``finished``). ``end_reasons`` lists "path_done" or "patience" per attempt;
    ``retries`` counts the relax-and-retry cycles of each attempt; ``efforts`` the effort each
    attempt started with (1 = the subject's unescalated push); ``ceilings`` the force (N) the person
    learned to keep under, per intent, after a harder push moved the board the wrong way (so far
    only a turn: the board slid instead).
    """

    def __init__(
        self,
        subject: Subject,
        attempts: list[Attempt],
        final_pause_s: float,
        board: BoardConfig,
        protocol: ProtocolConfig,
        rng: np.random.Generator,
        dt: float,
    ):
        self.subject = subject
        self.attempts = list(attempts)
        self.final_pause_s = final_pause_s
        self.lever = board.length_m
        self.weight = board.mass_kg * GRAVITY
        self.protocol = protocol
        self.dt = dt
        self._rng = rng
        # what the person saw delay_steps ago: a ring of board states and intentions
        self._ring: list[tuple | None] = [None] * max(1, round(subject.delay / dt))
        self._slot = 0
        self._yaw_weight = subject.translation_yaw_weight
        self._tolerance, self._stall, self._patience = subject.tolerance, subject.stall_extra, subject.patience
        self._k, self._c, self._fmax = subject.stiffness, subject.damping, subject.max_force
        self._kw, self._cw, self._tmax = subject.wrist_stiffness, subject.wrist_damping, subject.wrist_max
        self._tremor_base, self._tremor_gain = subject.tremor_base, subject.tremor_gain
        self._lift = subject.weight_share * self.weight
        self._slope = subject.forearm_slope
        # the draws: tremor first, then the sub-movements (speed, x, y, z corrections), each its own stream
        tremor_ss, sub_ss, sway_ss = np.random.SeedSequence(int(rng.integers(2**63))).spawn(3)
        self._tremor = _NoiseBank(np.random.default_rng(tremor_ss), *_narrow_band(subject.tremor_hz, dt, 2.0), 3)
        self._sub = _NoiseBank(np.random.default_rng(sub_ss), *_narrow_band(subject.submovement_hz, dt, subject.submovement_bandwidth), 4)
        # the sway of the carried weight: AR(1) at the control rate, unit stationary sd, from rest
        phi = math.exp(-dt / subject.lift_sway_tau)
        self._sway = _NoiseBank(np.random.default_rng(sway_ss), [math.sqrt(1 - phi * phi)], [1.0, -phi], 1, warm_up=False)
        self._learned = 1.0  # the effort that last got the board going again
        # The hardest push that has turned the board as the person meant it to (the mean force felt
        # over a stretch of a turn's progress; None before any); and the ceiling learned from it once a
        # harder push made the turning board slide instead (_learn_ceiling)
        self._hardest_turn: float | None = None
        self.ceilings: dict[str, float] = {}
        self._felt_sum = self._felt_n = 0.0  # force felt (as seen, delayed) since the last progress mark
        self._mark_pose = None  # the board's pose (seen) at the last progress mark
        self._force = 0.0  # the hand's force magnitude of the last step
        self._demand = 1.0  # the attempt's speed over the person's own (>= 1): scales the force budget
        self._correcting = 0.0  # share of the sub-movement corrections in force (0 at rest, 1 moving)
        self._turning = self._sliding = 0.0  # the same for the grasp of a turn / of a translation
        self.end_reasons: list[str] = []
        self.retries: list[int] = []
        self.efforts: list[float] = []
        self.finished = False
        self.phase = "rest"
        self._index = -1  # attempt index being rested before / moved
        self._rest_left = attempts[0].pause_before_s if attempts else final_pause_s
        self._hold = None  # (H x, H y, yaw) the hand holds during rest
        self._path: IntendedPath | None = None
        self._prev_target = None

    # -- helpers -------------------------------------------------------------------------
    def _start_attempt(self, r_x: float, r_y: float, yaw: float) -> None:
        attempt = self.attempts[self._index]
        self._patience = attempt.patience_s if attempt.patience_s is not None else self.subject.patience
        self._path = plan_path(attempt, r_x, r_y, yaw, self.protocol, self.lever, self.subject.speed_factor)
        scale = self.subject.left_hand_scale if attempt.hand == "left" else 1.0
        self._k, self._c = self.subject.stiffness * scale, self.subject.damping * scale
        self._u = 0.0
        self._segment = None  # intent of the path segment the intention is in
        self._stalled = 0.0  # time since the board last came a tolerance further (restarts at a retry)
        self._since_mark = 0.0  # the same, not restarted by retries
        self._no_progress = 0.0  # time since the board last followed (a tolerance within retry_after): the patience
        self._mark = 0.0
        self._settle = 0.0
        self._relax_left = 0.0
        self._reached = False
        self._where = 0.0  # how far along the path the board is (m of H travel), its angle aside
        self._mark_pose = None
        self._felt_sum = self._felt_n = 0.0
        self._effort = 1.0 + self.subject.learning * (self._learned - 1.0)
        # The force budget follows the speed asked for: the cap and the stretch the person accepts
        # before waiting are the subject's at their own speed; through the robot's damping a turn or
        # a slide needs a force in proportion to its speed, so asked to go faster than their own
        # (Table 21's self-selected mean; the fast rotation of section 4.5), they push harder in that
        # proportion. At their own speed, or asked to go slower, the budget is their own.
        self._demand = 1.0
        if attempt.setting != "self_selected" and attempt.path != "combined":
            own = self.protocol.speed_rotation[0] if attempt.path == "rotation" else self.protocol.speed_translation[0]
            self._demand = max(1.0, attempt.speed / own)
        self._fmax = self.subject.max_force * self._demand
        self.efforts.append(self._effort)
        self.retries.append(0)
        self.phase = "move"

    def _end_attempt(self, reason: str, hold) -> None:
        self.end_reasons.append(reason)
        self._hold = hold
        self.phase = "rest"
        last = self._index + 1 >= len(self.attempts)
        self._rest_left = self.final_pause_s if last else self.attempts[self._index + 1].pause_before_s

    def _learn_ceiling(self, seen) -> None:
        """Turning the board, a push harder than any that turned it, and the grip slid: keep under what worked.

        Called while a turn makes no progress and the push since the last progress (its mean force,
        as felt) is harder than the hardest that has turned the board. If the grip has slid sideways
        by more than the tolerance since that progress (the board slides instead of turning), the
        person keeps their push, for turns and the rest of the trial, under the hardest one that
        turned it: section 4.4's person rotated slowly under the switching function and "figured out
        how translation and rotation switches work". Only what the board did decides it: a board
        that slides at a force that has turned it before says nothing of force, and a robot that
        never lets the board turn (held in translation mode) teaches nothing, since nothing worked.
        A translation is not judged so: a board that turns under a sideways push still moves the
        hand the way it pushes, and the thesis' person pushed on through such a turn until the
        recognizer followed (section 4.5, Fig. 29).
        """
        mx, my, myaw = self._mark_pose
        if abs(-(seen[0] - mx) * math.sin(myaw) + (seen[1] - my) * math.cos(myaw)) > self._tolerance:
            worked = self._hardest_turn
            self.ceilings["rotation"] = min(self.ceilings.get("rotation", worked), worked)

    def initial_lift(self) -> float:
        """Vertical force (N) the hand already applies when the recording starts."""
        return self.subject.weight_share * self.weight

    # -- the step ------------------------------------------------------------------------
    def step(self, x: float, y: float, yaw: float, vx: float, vy: float, wz: float):
        """Action for the board state (flange pose R and its velocity, base frame) at this step.

        Returns ``(force, wrist_torque, intent)``: force (fx, fy, fz) in N in the base frame at H,
        wrist torque in N·m about the vertical, intent "rotation"/"translation"/"rest".
        """
        L, dt = self.lever, self.dt
        cy, sy = math.cos(yaw), math.sin(yaw)
        hx, hy = x + L * cy, y + L * sy
        if self._hold is None:
            self._hold = (hx, hy, yaw)
        sub = self._sub.row()
        intent = "rest"
        moving = False
        intended_arc = None
        if self.phase == "rest":
            target = self._hold
            self._rest_left -= dt
            if self._rest_left <= 0.0:
                if self._index + 1 >= len(self.attempts):
                    self.finished = True
                else:
                    self._index += 1
                    self._start_attempt(x, y, yaw)
                    target = self._path.at(0.0)[:3]
        else:
            path = self._path
            # Two judgements of the board as seen now (delayed), against the intention of that
            # moment. Waiting: the person slows and stops while the hand is stretched ahead of
            # the board's end H (the board resists) by more than the effort allows, instead of
            # tearing at it. Progress along the path (the grip's displacement on a translation,
            # less any turn; the turn on a rotation) restarts the clocks whenever the board has
            # come a tolerance further, however slowly; while it does not, the effort grows
            # towards the subject's cap, the hand relaxes and retries now and then, and the
            # attempt is given up after the subject's patience.
            seen = self._ring[self._slot]
            rate = 1.0
            self._stalled += dt
            self._since_mark += dt
            self._no_progress += dt
            if seen is not None and seen[3] is not None:
                stretch = math.hypot(seen[6] - seen[4], seen[7] - seen[5])
                budget = self._demand  # the stretch accepted grows with the speed asked for (_start_attempt)
                rate = 1.0 - (stretch - self._tolerance * budget) / (self._stall * self._effort * budget)
                rate = 0.0 if rate < 0.0 else (1.0 if rate > 1.0 else rate)
                progress = path.progress(seen[0], seen[1], seen[2], seen[3], self._yaw_weight)
                self._where = path.progress(seen[0], seen[1], seen[2], seen[3], 0.0, hand=(seen[4], seen[5]))
                end = path.total - 2.0 * self._tolerance
                # there: the grip has come the whole way (whatever the board's angle did, which the
                # robot's mode may not let the person undo), or the hand's end has with the board
                # near its planned angle (a board turned instead of moved is not there)
                # or, the intention in the path's last segment, the board has done that segment (a
                # turn left short before a translation cannot be made up in translation mode)
                self._reached = (
                    path.progress(seen[0], seen[1], seen[2], seen[3], 0.0) >= end
                    or (self._where >= end and abs(seen[2] - path.end[2]) < ANGLE_ACCEPTED_RAD)
                    or (seen[3] >= path.pieces[-1][1] > 0.0 and path.last_segment_done(seen[0], seen[1], seen[2], 2.0 * self._tolerance))
                )
                self._felt_sum += seen[8]
                self._felt_n += 1.0
                if self._mark_pose is None:
                    self._mark_pose = seen[:3]
                if progress >= self._mark + self._tolerance:
                    if self._stalled > 0.5:  # it took a harder push: remember what worked
                        self._learned = self._effort
                    if self._since_mark <= self.subject.retry_after:  # a board that creeps is not following
                        self._no_progress = 0.0
                    self._mark, self._stalled, self._since_mark = progress, 0.0, 0.0
                    if self._segment == "rotation":
                        felt = self._felt_sum / self._felt_n
                        self._hardest_turn = felt if self._hardest_turn is None else max(felt, self._hardest_turn)
                    self._felt_sum = self._felt_n = 0.0
                    self._mark_pose = seen[:3]
                elif self._segment == "rotation" and self._hardest_turn is not None and self._felt_sum / self._felt_n > self._hardest_turn:
                    self._learn_ceiling(seen)
            if self._stalled > 0.5:  # saturating escalation while the board does not follow
                self._effort += dt * self.subject.effort_rate * (self.subject.effort_cap - self._effort)
            reached = self._reached
            if self._relax_left > 0.0:
                rate = 0.0
                self._relax_left -= dt
                if self._relax_left <= 0.0:  # retry: the intention resumes from where the board got to
                    # (within the segment it is in: a finished translation is not redone)
                    arc = min_jerk(self._u / path.duration) * path.total
                    where = max(self._where, path.segment_start(arc))
                    self._u = path.duration * min_jerk_inverse(where / path.total) if path.total > 0 else 0.0
                    self._prev_target = None  # a new equilibrium, not a movement of the old one
            elif self._stalled >= self.subject.retry_after and not reached:
                self._relax_left, self._stalled = self.subject.relax, 0.0
                self.retries[-1] += 1
                self._prev_target = None
            if self._relax_left <= 0.0:
                speed = 1.0 + self.subject.submovement_depth * sub[0]  # sub-movements
                rate *= 0.0 if speed < 0.0 else speed
            u = self._u + rate * dt
            done = u >= path.duration
            if done:
                u = path.duration
                self._settle += dt
            self._u = u
            s_path = min_jerk(u / path.duration)
            intended_arc = s_path * path.total
            tx, ty, tyaw, intent = path.at(s_path)
            if intent != self._segment:
                self._mark_pose = None  # a new kind of movement: its own judgement of direction
                self._felt_sum = self._felt_n = 0.0
                if intent == "rotation" and self._segment is not None and seen is not None:
                    # a rotation that follows a translation turns the board about the grip where
                    # the person sees it when the rotation begins, not where the plan put it
                    path.recenter(intended_arc, seen[0], seen[1])
                    tx, ty, tyaw, intent = path.at(s_path)
                self._segment = intent
            if intent == "rotation" and seen is not None:
                # the person turns the board about the grip where they see it, not about a point
                # in the room: the hand's target is the intended angle about the seen grip
                tx, ty = seen[0] + L * math.cos(tyaw), seen[1] + L * math.sin(tyaw)
            elif intent == "translation" and seen is not None:
                # the person moves the board as it is sideways: the hand's target is the seen end H
                # moved by what the grip still lacks, sideways and along the board, not the board's
                # planned pose (a board turned on the way is not turned back through the hand's
                # position); along the board, only the share below is kept, so a board pulled along
                # itself by the grasp is held near the path instead of drifting to the workspace edge
                ux, uy = math.cos(tyaw), math.sin(tyaw)
                nx, ny = -uy, ux
                gx, gy = tx - L * ux - seen[0], ty - L * uy - seen[1]  # what the grip lacks
                lacking, lacking_along = gx * nx + gy * ny, gx * ux + gy * uy
                tx = seen[4] + lacking * nx + lacking_along * ux
                ty = seen[5] + lacking * ny + lacking_along * uy
            if seen is not None:
                # the person moves the board sideways or turns it; pulling or pushing it along its
                # own axis (as seen) is not part of either, so only a share of the stretch along that
                # axis is kept: the hand does not drag the board, and the robot, to a point in the room
                ux, uy = math.cos(seen[2]), math.sin(seen[2])
                along = (tx - seen[4]) * ux + (ty - seen[5]) * uy
                drop = (1.0 - self.subject.along_board_share) * along
                tx, ty = tx - drop * ux, ty - drop * uy
            if self._relax_left > 0.0 and seen is not None:
                tx, ty, tyaw = seen[4], seen[5], seen[2]  # relaxed: the hand goes with the board
            target = (tx, ty, tyaw)
            moving = True
            if done and reached and (rate >= 1.0 or self._settle >= self.protocol.done_settle_s):
                self._end_attempt("path_done", target)
            elif not reached and self._no_progress >= self._patience:  # got there: settle, not patience
                self._end_attempt("patience", (hx, hy, yaw))  # gives up: holds where the board is
                target, moving = self._hold, False
        # the equilibrium point's velocity: along the path only (no jump at a phase change)
        prev = self._prev_target if (moving and self._prev_target is not None) else target
        self._prev_target = target if moving else None
        self._ring[self._slot] = (x, y, yaw, intended_arc, hx, hy, target[0], target[1], self._force)
        self._slot = (self._slot + 1) % len(self._ring)
        inv = 1.0 / dt
        hvx, hvy = vx - L * sy * wz, vy + L * cy * wz
        k, c = self._k, self._c
        # corrections belong to a movement: they fade in and out over ~0.3 s, none at rest (where
        # the real board stands still, and a Tz without dead zone would turn it)
        self._correcting += (dt / 0.3) * ((1.0 if self.phase == "move" else 0.0) - self._correcting)
        e = self.subject.correction_sd * self._correcting
        fx = k * (target[0] + e * sub[1] - hx) + c * ((target[0] - prev[0]) * inv - hvx)
        fy = k * (target[1] + e * sub[2] - hy) + c * ((target[1] - prev[1]) * inv - hvy)
        # the grasp while the board moves: a small pull towards the person, and, turning it, a push
        # towards the robot's grip with the sideways force (faded in and out as the corrections are)
        self._turning += (dt / 0.3) * ((1.0 if moving and intent == "rotation" else 0.0) - self._turning)
        self._sliding += (dt / 0.3) * ((1.0 if moving and intent == "translation" else 0.0) - self._sliding)
        sideways = -fx * sy + fy * cy
        along = self.subject.moving_pull * self._correcting - self.subject.rotation_inward_share * abs(sideways) * self._turning
        fx, fy = fx + along * cy, fy + along * sy
        magnitude = math.hypot(fx, fy)
        fmax = self._fmax
        ceiling = self.ceilings.get(intent)
        if ceiling is not None and ceiling < fmax:
            fmax = ceiling
        if magnitude > fmax:
            fx, fy, magnitude = fx * fmax / magnitude, fy * fmax / magnitude, fmax
        self._force = magnitude
        tau = self._kw * (target[2] - yaw) + self._cw * ((target[2] - prev[2]) * inv - wz)
        tmax = self._tmax
        tau = -tmax if tau < -tmax else (tmax if tau > tmax else tau)
        tremor = self._tremor.row()
        amp = self._tremor_base + self._tremor_gain * magnitude
        # the grasp: force along the board (towards the person) comes with a vertical share
        sway = self._sway.row()[0]
        lift = (
            self._lift * (1.0 + self.subject.lift_sway * self._correcting * sway)
            + self._slope * (fx * cy + fy * sy)
            + self.subject.vertical_correction * k * e * sub[3]
            + self.subject.translation_lift * self._sliding
            + self.subject.moving_lift * self._correcting
        )
        return (fx + amp * tremor[0], fy + amp * tremor[1], lift + amp * tremor[2]), tau, intent
