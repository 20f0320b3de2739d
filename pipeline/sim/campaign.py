"""The protocols of section 3.5 as campaigns, the simulation loop, and campaign output as MCAP.

Loop order at every control step k (t = k · 10 ms):
1. the sensor samples the wrench (MuJoCo's sensors of the last physics substep, i.e. the state
   1 ms before t: a sensor latency of one physics step), with the flange's speed (the estimate
   vibrates while the robot moves);
2. at every 25 Hz tick the recognizer hook sees that raw sample (and joint 7) and returns the mode;
3. the admittance controller sets the servo destination from the measured pose;
4. the person (or a test actor) sets its hand wrench from the board's pose and velocity;
5. the physics runs one control period (``mj_step(..., nstep=substeps)``).
Nothing here passes a label or the mode to the person; the hook sees only the raw wrench.

All randomness comes from the config seed and the trial id (``seed_sequence``).
"""

from __future__ import annotations


import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from pipeline import __version__
from pipeline.core.catalog import CAMPAIGNS as CATALOG_CAMPAIGNS, TICK_HZ
from pipeline.core.errors import ConfigError
from pipeline.core.trial import JointSeries, LabelSeries, PoseSeries, TrialData, WrenchSeries
from pipeline.sim.config import SimConfig
from pipeline.sim.controller import MODES, AdmittanceController
from pipeline.sim.path import Attempt
from pipeline.sim.person import Person, draw_subject, seed_sequence, trial_variant
from pipeline.sim.scene import Scene, build_scene
from pipeline.sim.sensor import SensorModel, joint7

log = logging.getLogger(__name__)

# hook(t_s, wrench_raw (6,), mode in force, joint-7 angle in rad) -> mode from this tick on.
# The joint angle is the robot's own encoder reading, which the 2016 Ty calibration needs.
Hook = Callable[[float, np.ndarray, str, float], str]
HookFactory = Callable[[str], Hook]


# name -> (kind, task, robot mode held or None for closed loop, speed setting): the catalog's campaigns
CAMPAIGNS: dict[str, tuple[str, str, str | None, str]] = {name: (c.kind, c.task, c.mode, c.speed) for name, c in CATALOG_CAMPAIGNS.items()}


def fixed_mode(mode: str) -> Hook:
    """A hook that always returns ``mode`` (the robot held in one admittance mode)."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES} (got {mode!r})")

    def hook(t_s: float, wrench_raw: np.ndarray, current: str, joint7: float) -> str:
        return mode

    hook.name = f"fixed_{mode}"
    hook.records_prediction = False
    return hook


def campaign_trial_ids(name: str, cfg: SimConfig) -> list[str]:
    """Trial ids of campaign ``name`` in order (for grouping trials into jobs)."""
    if name not in CAMPAIGNS:
        raise ConfigError("config", "campaign", f"expected one of {sorted(CAMPAIGNS)}, got {name!r}")
    kind, _, held, _ = CAMPAIGNS[name]
    if kind == "train":
        n = 2 * cfg.protocol.train_trials_per_intent
    else:
        n = cfg.protocol.eval_trials if held is None else cfg.protocol.fixed_trials
    return [f"{name}_{k:02d}" for k in range(n)]


# ----------------------------------------------------------------------------- trial plans


@dataclass(frozen=True)
class TrialSpec:
    """Everything that defines one trial before it runs (drawn from the seed and trial id)."""

    campaign: str
    trial_id: str
    task: str
    path: str  # "rotation", "translation", "combined"
    condition: str  # robot mode held, or "closed_loop"
    initial_mode: str
    subject: str
    hand: str
    direction: str
    speed: str
    start: tuple[float, float, float]  # flange pose (x, y, yaw) at t = 0
    attempts: tuple[Attempt, ...]
    final_pause_s: float


def _start_pose(path: str, direction: int, cfg: SimConfig) -> tuple[float, float, float]:
    p = cfg.protocol
    half = p.translation_m / 2
    if path == "rotation":
        return (0.0, 0.0, -direction * p.rotation_rad / 2)
    if path == "translation" or direction > 0:
        return (0.0, -direction * half, 0.0)
    return (0.0, half, p.combined_rotation_rad)  # combined, the way back starts rotated


def _draw_speed(rng: np.random.Generator, mean_sd: tuple[float, float]) -> float:
    mean, sd = mean_sd
    return float(max(0.3 * mean, rng.normal(mean, sd)))


def trial_spec(campaign: str, trial_id: str, cfg: SimConfig, seed: int) -> TrialSpec:
    """The plan of one trial: subject, attempts (paths, directions, hands, speeds, pauses)."""
    if trial_id not in campaign_trial_ids(campaign, cfg):
        raise ConfigError("config", "trial_id", f"expected a trial of {campaign}, got {trial_id!r}")
    kind, task, held, speed_setting = CAMPAIGNS[campaign]
    p = cfg.protocol
    index = int(trial_id.rsplit("_", 1)[1])
    rng = np.random.default_rng(seed_sequence(seed, f"plan:{trial_id}"))
    subject = p.subjects[index % len(p.subjects)]

    def pause() -> float:
        return float(rng.uniform(*p.pause_s))

    speeds = {
        ("rotation", "self_selected"): p.speed_rotation,
        ("translation", "self_selected"): p.speed_translation,
        ("rotation", "fast"): p.speed_fast_rotation,
        ("translation", "slow"): p.speed_slow_translation,
    }

    def attempt(path: str, direction: int) -> Attempt:
        hand = "right" if direction > 0 else "left"
        if path == "combined":
            return Attempt(path, direction, hand, _draw_speed(rng, p.speed_translation), pause(), _draw_speed(rng, p.speed_rotation))
        return Attempt(path, direction, hand, _draw_speed(rng, speeds[(path, speed_setting)]), pause(), setting=speed_setting)

    if kind == "train":
        path = "rotation" if index % 2 == 0 else "translation"
        directions = [1 if a % 2 == 0 else -1 for a in range(p.train_attempts_per_trial)]
        attempts = tuple(attempt(path, d) for d in directions)
        hand = direction = "both"
        start = _start_pose(path, 1, cfg)
        task = path.upper()
    else:
        path = task.lower()
        d = 1 if index % 2 == 0 else -1
        attempts = (attempt(path, d),)
        hand, direction = attempts[0].hand, ("forward" if d > 0 else "back")
        start = _start_pose(path, d, cfg)
    condition = held if held is not None else "closed_loop"
    final_pause = pause()
    if kind == "train":  # drawn last, so that every earlier draw stays as it was
        attempts = tuple(replace(a, patience_s=float(rng.uniform(*p.train_patience_s))) for a in attempts)
    return TrialSpec(
        campaign,
        trial_id,
        task,
        path,
        condition,
        held or "impedance",
        subject,
        hand,
        direction,
        speed_setting,
        start,
        attempts,
        final_pause,
    )


# ----------------------------------------------------------------------------- the loop


@dataclass
class LoopRecord:
    """What one run of the loop produced, at the control rate unless said otherwise."""

    t_ns: np.ndarray  # (n,)
    wrench_raw: np.ndarray  # (n, 6) robot convention, before calibration
    pose: np.ndarray  # (n, 3) measured flange x, y (m), yaw (rad)
    human: np.ndarray  # (n, 4) hand force fx, fy, fz (N, base frame, at H), wrist torque (N·m)
    mode: LabelSeries
    intent: LabelSeries
    predicted: LabelSeries | None


class _Changes:
    def __init__(self):
        self.t: list[int] = []
        self.v: list[str] = []

    def add(self, t_ns: int, value: str) -> None:
        if not self.v or self.v[-1] != value:
            self.t.append(t_ns)
            self.v.append(value)

    def series(self) -> LabelSeries:
        return LabelSeries(np.asarray(self.t, dtype=np.int64), tuple(self.v))


def run_loop(
    cfg: SimConfig,
    scene: Scene,
    start: tuple[float, float, float],
    actor,
    hook: Hook,
    initial_mode: str,
    sensor: SensorModel,
    max_duration_s: float,
    initial_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> LoopRecord:
    """Run the closed loop until ``actor.finished`` or ``max_duration_s``.

    ``actor``: an object with ``step(x, y, yaw, vx, vy, wz) -> (force, wrist_torque, intent)``,
    ``initial_lift() -> N`` (vertical hand force at t = 0) and ``finished``, or None (nobody holds the board; intent "rest"). ``initial_velocity``
    (flange frame vx, vy in m/s, wz in rad/s) starts the admittance state and the flange moving.
    """
    model, data = scene.model, scene.new_data(*start)
    controller = AdmittanceController(cfg.robot, cfg.servo)
    vx0, vy0, wz0 = initial_velocity
    controller.set_velocity(vx0, vy0, wz0)
    c0, s0 = math.cos(start[2]), math.sin(start[2])
    data.qvel[:] = (c0 * vx0 - s0 * vy0, s0 * vx0 + c0 * vy0, wz0)
    half = cfg.board.length_m / 2
    board = scene.board_id
    if actor is not None:  # the person already holds the board when the recording starts
        fz = actor.initial_lift()
        data.xfrc_applied[board] = (0.0, 0.0, fz, half * s0 * fz, -half * c0 * fz, 0.0)
    mujoco.mj_forward(model, data)
    dt = 1.0 / cfg.robot.control_hz
    dt_ns = round(dt * 1e9)
    tick_every = round(cfg.robot.control_hz / TICK_HZ)
    n_max = int(round(max_duration_s * cfg.robot.control_hz))
    substeps = scene.substeps
    record_prediction = getattr(hook, "records_prediction", True)

    # rows as tuples (the sensor's readings too): the garbage collector untracks tuples of floats
    rows_w: list[tuple[float, ...]] = []
    rows_p: list[tuple[float, float, float]] = []
    rows_h: list[tuple[float, float, float, float]] = []
    modes, intents, predicted = _Changes(), _Changes(), _Changes()
    mode = initial_mode
    qpos, qvel, ctrl, xfrc, sensordata = data.qpos, data.qvel, data.ctrl, data.xfrc_applied, data.sensordata
    read, control = sensor.read, controller.step
    step = mujoco.mj_step
    actor_step = actor.step if actor is not None else None
    xfrc_board = xfrc[board]  # a view: writing into it sets the applied wrench
    add_w, add_p, add_h = rows_w.append, rows_p.append, rows_h.append
    cos, sin = math.cos, math.sin
    last_intent = last_mode = None
    for k in range(n_max):
        x, y, yaw = qpos.tolist()  # Python floats: numpy scalars would slow every step below
        vx, vy, wz = qvel.tolist()
        wrench = read(sensordata, yaw, math.sqrt(vx * vx + vy * vy))  # the estimate vibrates while moving
        if k % tick_every == 0:
            t_ns = k * dt_ns
            decided = hook(k * dt, np.array(wrench), mode, float(joint7(cfg.sensor, yaw)))
            if decided not in MODES:
                raise ValueError(f"recognizer hook returned {decided!r} at t={k * dt:.2f} s (expected one of {MODES})")
            mode = decided
            if mode != last_mode:  # both series hold the mode at each change
                modes.add(t_ns, mode)
                if record_prediction:
                    predicted.add(t_ns, mode)
                last_mode = mode
        ctrl[0], ctrl[1], ctrl[2] = control(wrench, mode, x, y, yaw)
        if actor is not None:
            if actor.finished:
                break
            (fx, fy, fz), tau, intent = actor_step(x, y, yaw, vx, vy, wz)
            rx, ry = half * cos(yaw), half * sin(yaw)  # H relative to the board's centre of mass
            xfrc_board[:] = (fx, fy, fz, ry * fz, -rx * fz, rx * fy - ry * fx + tau)
            add_h((fx, fy, fz, tau))
        else:
            intent = "rest"
            add_h((0.0, 0.0, 0.0, 0.0))
        if intent is not last_intent:
            intents.add(k * dt_ns, intent)
            last_intent = intent
        add_w(wrench)
        add_p((x, y, yaw))
        step(model, data, nstep=substeps)
    if actor is not None and not actor.finished and len(rows_w) >= n_max:
        log.warning("trial hit max_duration_s=%s before the person finished", max_duration_s)
    n = len(rows_w)
    return LoopRecord(
        t_ns=np.arange(n, dtype=np.int64) * dt_ns,
        wrench_raw=np.asarray(rows_w, dtype=np.float64).reshape(n, 6),
        pose=np.asarray(rows_p, dtype=np.float64).reshape(n, 3),
        human=np.asarray(rows_h, dtype=np.float64).reshape(n, 4),
        mode=modes.series(),
        intent=intents.series(),
        predicted=predicted.series() if record_prediction else None,
    )


def held_rest(cfg: SimConfig, scene: Scene, start: tuple[float, float, float], sensor: SensorModel, duration_s: float) -> LoopRecord:
    """The robot holding its pose (no admittance), nobody at the board: what its sensor reads.

    The hanging board's wrench is static, so MuJoCo is evaluated once; the sensor model is read at
    the control rate as in :func:`run_loop`.
    """
    data = scene.new_data(*start)
    n = int(round(duration_s * cfg.robot.control_hz))
    dt_ns = round(1e9 / cfg.robot.control_hz)
    wrench = np.array([sensor.read(data.sensordata, start[2]) for _ in range(n)], dtype=np.float64).reshape(n, 6)
    none = LabelSeries(np.zeros(1, dtype=np.int64), ("impedance",))
    return LoopRecord(
        t_ns=np.arange(n, dtype=np.int64) * dt_ns,
        wrench_raw=wrench,
        pose=np.tile(np.asarray(start, dtype=np.float64), (n, 1)),
        human=np.zeros((n, 4)),
        mode=none,
        intent=LabelSeries(np.zeros(1, dtype=np.int64), ("rest",)),
        predicted=None,
    )


def _max_duration(spec: TrialSpec, cfg: SimConfig) -> float:
    p = cfg.protocol
    total = spec.final_pause_s + 5.0
    for a in spec.attempts:
        nominal = {"rotation": p.rotation_rad / a.speed, "translation": p.translation_m / a.speed}.get(
            a.path, p.translation_m / a.speed + p.combined_rotation_rad / max(a.rotation_speed, 1e-6)
        )
        total += a.pause_before_s + 3 * nominal + p.done_settle_s + cfg.person.patience_s[1] + 5.0
    return total


def simulate_trial(
    spec: TrialSpec, cfg: SimConfig, seed: int, hook: Hook | None = None, scene: Scene | None = None, dataset: str = "sim"
) -> TrialData:
    """Simulate one planned trial and return it in memory (the MCAP contract's content);
    ``dataset`` names the simulated dataset in its metadata (the config's, ``sim`` by default)."""
    scene = scene or build_scene(cfg)
    hook = hook or fixed_mode(spec.initial_mode)
    root = seed_sequence(seed, f"trial:{spec.trial_id}")
    variant_ss, sensor_ss, person_ss = root.spawn(3)
    subject = trial_variant(draw_subject(spec.subject, seed, cfg.person), np.random.default_rng(variant_ss), cfg.person.trial_jitter)
    dt = 1.0 / cfg.robot.control_hz
    person = Person(subject, list(spec.attempts), spec.final_pause_s, cfg.board, cfg.protocol, np.random.default_rng(person_ss), dt)
    sensor = SensorModel(cfg.sensor, np.random.default_rng(sensor_ss), dt)
    record = run_loop(cfg, scene, spec.start, person, hook, spec.initial_mode, sensor, _max_duration(spec, cfg))
    metadata = {
        "dataset": dataset,
        "trial_id": spec.trial_id,
        "task": spec.task,
        "condition": spec.condition,
        "subject": spec.subject,
        "hand": spec.hand,
        "direction": spec.direction,
        "speed": spec.speed,
        "seed": str(seed),
        "config_hash": cfg.hash(),
        "software_version": __version__,
        "campaign": spec.campaign,
        "path": spec.path,
        "recognizer": getattr(hook, "name", getattr(hook, "__name__", "hook")),
        "end_reason": ",".join(person.end_reasons),
        "retries": ",".join(str(n) for n in person.retries),  # relax-and-retry cycles per attempt
        "start_effort": ",".join(f"{e:.3f}" for e in person.efforts),  # 1 = unescalated; > 1: learned
        # the force the person learned to keep under, per intent, after a harder push moved the board
        # the wrong way (so far: a turn that slid; "" when it never happened)
        "force_ceiling": ",".join(f"{k}:{v:.3f}" for k, v in sorted(person.ceilings.items())),
        "n_attempts": str(len(spec.attempts)),
        "speeds": ",".join(f"{a.speed:.4f}" for a in spec.attempts),
        "sensor": cfg.sensor.kind,
        "servo_lag_s": repr(cfg.servo.lag_s),
        "servo_lag_yaw_s": repr(cfg.servo.lag_yaw_s),
        "servo_dead_time_s": repr(cfg.servo.dead_time_s),
        "servo_dead_time_yaw_s": repr(cfg.servo.dead_time_yaw_s),
    }
    return to_trial_data(record, metadata, cfg)


def to_trial_data(record: LoopRecord, metadata: dict[str, str], cfg: SimConfig) -> TrialData:
    """Package a loop record as :class:`TrialData` (aux topics at ``output.aux_rate_hz``)."""
    t, pose = record.t_ns, record.pose
    every = round(cfg.robot.control_hz / cfg.output.aux_rate_hz)
    aux = slice(None, None, every)
    half = cfg.board.length_m / 2
    yaw = pose[:, 2]
    z = cfg.board.height_m
    predicted = {}
    if record.predicted is not None:
        predicted[metadata.get("recognizer", "")] = record.predicted
    return TrialData(
        metadata=dict(metadata),
        wrench=WrenchSeries(t, record.wrench_raw[:, :3], record.wrench_raw[:, 3:], frame_id="flange"),
        pose=PoseSeries.planar(t, pose[:, 0], pose[:, 1], yaw, z=z, frame_id="base"),
        mode=record.mode,
        intent=record.intent,
        predicted=predicted,
        human_wrench=WrenchSeries(
            t[aux], record.human[aux, :3], np.column_stack([np.zeros((len(t[aux]), 2)), record.human[aux, 3]]), frame_id="base"
        ),
        object_pose=PoseSeries.planar(
            t[aux], pose[aux, 0] + half * np.cos(yaw[aux]), pose[aux, 1] + half * np.sin(yaw[aux]), yaw[aux], z=z, frame_id="base"
        ),
        joints=JointSeries(t[aux], ("J7",), joint7(cfg.sensor, yaw[aux])[:, None]),
    )


# ----------------------------------------------------------------------------- campaigns


def run_campaign(
    name: str,
    out_dir: Path,
    cfg: SimConfig,
    seed: int,
    trial_ids: list[str] | None = None,
    hook_factory: HookFactory | None = None,
    dataset: str = "sim",
) -> list[Path]:
    """Simulate campaign ``name`` (or the listed ``trial_ids`` of it) into ``out_dir/<trial_id>.mcap``.

    ``out_dir`` is the campaign's folder (``raw/sim/<campaign>``). ``hook_factory(trial_id)``
    gives the recognizer of a closed-loop trial; without it (and always for campaigns that hold
    the robot in one mode) the robot is held in the campaign's mode, ``impedance`` for the
    closed-loop ones until recognizers exist. Each file is written atomically.
    """
    from pipeline.io.mcap_writer import write_trial

    all_ids = campaign_trial_ids(name, cfg)
    ids = all_ids if trial_ids is None else list(trial_ids)
    unknown = [t for t in ids if t not in all_ids]
    if unknown:
        raise ConfigError("config", "trial_ids", f"expected trials of {name}, got {unknown}")
    held = CAMPAIGNS[name][2]
    scene = build_scene(cfg)
    out_dir = Path(out_dir)
    paths = []
    for i, trial_id in enumerate(ids, 1):
        spec = trial_spec(name, trial_id, cfg, seed)
        hook = hook_factory(trial_id) if (hook_factory is not None and held is None) else None
        trial = simulate_trial(spec, cfg, seed, hook, scene, dataset)
        path = out_dir / f"{trial_id}.mcap"
        write_trial(path, trial)
        paths.append(path)
        log.info(
            "%s: %d/%d %s (%.1f s simulated, %s)",
            name,
            i,
            len(ids),
            trial_id,
            len(trial.wrench) / cfg.robot.control_hz,
            trial.metadata["end_reason"],
        )
    return paths


def trial_groups(name: str, cfg: SimConfig, n_groups: int) -> list[list[str]]:
    """The campaign's trial ids split into ``n_groups`` contiguous groups of near-equal size (jobs)."""
    if n_groups < 1:
        raise ConfigError("config", "n_groups", f"expected >= 1, got {n_groups}")
    ids = campaign_trial_ids(name, cfg)
    n_groups = min(n_groups, len(ids))
    bounds = [round(i * len(ids) / n_groups) for i in range(n_groups + 1)]
    return [ids[a:b] for a, b in zip(bounds, bounds[1:])]
