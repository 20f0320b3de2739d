"""The identified robot simulated again (MuJoCo, :mod:`pipeline.sim`), and the same estimators applied.

:func:`simulate_check` runs short simulations with the identified values (:func:`sim_config_for`, or the
workflow's ``sim:`` config): the real log's forces driving the simulated robot alone
(:func:`replay_forces`), with and without the identified dead time; the sensor at rest on a held robot and
on an admitting one; a translation, a rotation and an impedance trial of the simulated person. Each
simulation is resampled to the frames contract in-process (:func:`pipeline.io.ingest.resample`, with
:data:`SIM_DATASET` as the simulated dataset's calibration) and goes through the estimators of
:mod:`pipeline.studies.identify_estimators`; :mod:`pipeline.studies.identify_table` sets the results
beside the real log's.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import polars as pl

from pipeline.core.thesis import CALIBRATION_2016_N
from pipeline.core.config import DatasetConfig
from pipeline.io.ingest import resample
from pipeline.sim.campaign import fixed_mode, held_rest, run_loop, simulate_trial, to_trial_data, trial_spec
from pipeline.sim.config import SimConfig, sim_config_from_dict
from pipeline.sim.person import seed_sequence
from pipeline.sim.scene import build_scene
from pipeline.sim.sensor import SensorModel
from pipeline.studies.identify_estimators import _grip_offset, _pushes, _rest_noise, _servo_fit, _sideways, _yaw
from pipeline.studies.identify_log import LeaveOut, _tick_s, _Trial, _trials, _velocities
from pipeline.studies.identify_results import (
    BinnedRelation,
    GripOffset,
    IdentifyConfig,
    LagFit,
    Pushes,
    RestNoise,
    RobotIdentification,
    _plain,
)


@dataclass(frozen=True)
class SimCheck:
    """The same estimators applied to short simulations of the identified robot."""

    sim_overrides: dict
    rest: RestNoise
    sideways: BinnedRelation
    yaw: BinnedRelation
    servo_xy: LagFit  # fitted on the sideways trial
    servo_yaw: LagFit  # fitted on the rotation trial
    rest_moving_share: float  # share of an admitting unheld robot's ticks where it crept (faster than "still")
    sideways_trial_s: float
    rotation_trial_s: float
    # The real log's forces driving the simulated robot (no person, no board forces): the robot's
    # own force–velocity relation under the real excitation, on the real log's ticks and gaps.
    replay_sideways: BinnedRelation
    replay_servo_xy: LagFit
    replay_servo_yaw: LagFit
    # The same replay with the identified x/y dead time added to the simulated servo.
    replay_dead_time_s: float
    replay_dead_time_sideways: BinnedRelation
    sideways_pushes: Pushes  # of the simulated person's sideways trial
    grip: GripOffset  # of a simulated impedance trial

    def to_dict(self) -> dict:
        return _plain(dataclasses.asdict(self))


SIM_DATASET = {
    "max_gap_ms": 200,
    "calibration": {"offsets": dict(CALIBRATION_2016_N), "ty_correction": "running2hmms", "joint7_name": "J7"},
}


def sim_config_for(ident: RobotIdentification, base=None):
    """``base`` (default SimConfig()) with the identified servo lags and sensor noise."""
    base = base or SimConfig()
    section = base.to_dict()
    for group, values in ident.sim_overrides().items():
        section[group] = {**section[group], **values}
    return sim_config_from_dict(section)


class _ReplaySensor:
    """Stands in for the sensor model: hands the controller a recorded wrench, one row per control step."""

    def __init__(self, rows: list[list[float]]):
        self._rows, self._next = rows, 0

    def read(self, sensordata, yaw: float, speed: float = 0.0) -> list[float]:
        row = self._rows[min(self._next, len(self._rows) - 1)]
        self._next += 1
        return row


def replay_forces(trials: list[_Trial], sim_cfg, scene=None) -> list[_Trial]:
    """Each trial's calibrated forces driving the simulated robot in impedance mode; its pose replaced.

    The forces are handed to the controller as the robot would have read them (the calibration
    offsets put back, each 25 Hz sample held for its control steps); nobody holds the board. The
    workspace is opened so that the log's wanderings are not clipped. Velocities are taken on the
    real trial's ticks with its gaps, so the estimators see the same ticks as for the real log.
    """
    wide = (-1e3, 1e3)
    sim_cfg = dataclasses.replace(sim_cfg, robot=dataclasses.replace(sim_cfg.robot, workspace_x=wide, workspace_y=wide, workspace_yaw=wide))
    scene = scene or build_scene(sim_cfg)
    r = sim_cfg.robot
    offsets = np.array([r.calibration_fx, r.calibration_fy, r.calibration_fz, 0.0, 0.0, 0.0])
    out = []
    for tr in trials:
        steps = max(1, int(round(_tick_s([tr]) * r.control_hz)))
        rows = np.repeat(tr.wrench - offsets, steps, axis=0).tolist()
        record = run_loop(
            sim_cfg, scene, (0.0, 0.0, 0.0), None, fixed_mode("impedance"), "impedance", _ReplaySensor(rows), len(rows) / r.control_hz
        )
        pose = record.pose[::steps][: len(tr.t)]
        x, y, yaw = pose[:, 0], pose[:, 1], np.unwrap(pose[:, 2])
        v_long, v_lat, rate = _velocities(tr.t, x, y, yaw, tr.gap)
        out.append(dataclasses.replace(tr, yaw=yaw, v_long=v_long, v_lat=v_lat, yaw_rate=rate))
    return out


def simulate_check(
    ident: RobotIdentification,
    frames: pl.DataFrame,
    seed: int = 2016,
    cfg: IdentifyConfig = IdentifyConfig(),
    sim_cfg=None,
    sideways_speeds_m_s: tuple[float, ...] = (0.1, 0.15, 0.1, 0.15),
    leave_out: LeaveOut | None = None,
) -> SimCheck:
    """Simulate the identified robot and estimate the same quantities as from the real log.

    - replay (``frames``: the real log the identification came from): its forces drive the simulated robot
      (:func:`replay_forces`); the force–velocity relation and the servo fits of the robot alone;

    - rest: no person, the robot holding its pose, one independent run per real still stretch
      (same durations), sensor model with the identified noise; every tick counts; and the share of
      ticks an admitting robot (impedance mode) creeps with the same sensor;
    - sideways: a translation-mode trial, the person translating sideways at
      ``sideways_speeds_m_s`` (intended; one attempt each, alternating directions);
    - yaw: a rotation-mode trial at the protocol's self-selected rotation speed;
    - grip offset: an impedance-mode trial of the simulated person.
    ``sim_cfg``: the SimConfig to run (default: :func:`sim_config_for` ``ident``); ``leave_out``: the
    ticks the identification left out, left out of the replay too.
    """
    sim_cfg = sim_cfg or sim_config_for(ident)
    dataset = DatasetConfig.from_dict("sim", SIM_DATASET)
    scene = build_scene(sim_cfg)
    dt = 1.0 / sim_cfg.robot.control_hz

    # The log's still stretches stood still although their Fx often passed the ±3 N dead zone
    # (nobody at the board: median 2.9 N, a tenth above 4.8 N): the robot was not admitting there.
    # So the sensor is compared at a held robot, one independent run per real still stretch (same
    # durations), every tick; an admitting robot with the same sensor creeps (the drift and the
    # calibration's residual against the dead zone): the share of its ticks that moved is reported.
    held_frames, admitting_frames = [], []
    for k, duration in enumerate(ident.rest.stretch_s):
        rng_held, rng_admitting = (np.random.default_rng(s) for s in seed_sequence(seed, f"identify:rest:{k}").spawn(2))
        held = held_rest(sim_cfg, scene, (0.0, 0.0, 0.0), SensorModel(sim_cfg.sensor, rng_held, dt), duration + 0.2)
        held_frames.append(resample(to_trial_data(held, {"dataset": "sim", "trial_id": f"rest_{k:02d}"}, sim_cfg), dataset))
        record = run_loop(
            sim_cfg,
            scene,
            (0.0, 0.0, 0.0),
            None,
            fixed_mode("impedance"),
            "impedance",
            SensorModel(sim_cfg.sensor, rng_admitting, dt),
            duration + 0.2,
        )
        trial = to_trial_data(record, {"dataset": "sim", "trial_id": f"rest_{k:02d}"}, sim_cfg)
        admitting_frames.append(resample(trial, dataset))
    rest = _rest_noise(_trials(pl.concat(held_frames, how="diagonal_relaxed"), cfg), cfg, still_only=False, fit=False)
    rest_trials = _trials(pl.concat(admitting_frames, how="diagonal_relaxed"), cfg)
    speed = np.concatenate([np.hypot(tr.v_long, tr.v_lat) for tr in rest_trials])
    rate = np.concatenate([np.abs(tr.yaw_rate) for tr in rest_trials])
    valid = np.isfinite(speed)
    moving_share = float(np.mean((speed[valid] >= cfg.still_speed_m_s) | (rate[valid] >= cfg.still_yaw_rate_rad_s)))

    def trial_frames(campaign: str, path: str, speeds: tuple[float, ...] | None):
        trial_id = f"{campaign}_00" if path == "rotation" else f"{campaign}_01"
        spec = trial_spec(campaign, trial_id, sim_cfg, seed)
        if speeds is not None:
            attempts = tuple(dataclasses.replace(spec.attempts[i % len(spec.attempts)], speed=float(v)) for i, v in enumerate(speeds))
            spec = dataclasses.replace(spec, attempts=attempts)
        trial = simulate_trial(spec, sim_cfg, seed, scene=scene)
        frames = resample(trial, dataset)
        return frames, float(frames["t_s"].max())

    sideways_frames, sideways_s = trial_frames("train_translation", "translation", sideways_speeds_m_s)
    rotation_frames, rotation_s = trial_frames("train_rotation", "rotation", None)
    sideways_trials, rotation_trials = _trials(sideways_frames, cfg), _trials(rotation_frames, cfg)
    impedance_frames, _ = trial_frames("train_impedance", "impedance", None)
    real_trials = _trials(frames, cfg, leave_out)
    replayed = replay_forces(real_trials, sim_cfg, scene)
    # the dead time is a controller setting (no new scene): the identified one, on x and y
    dead_time = ident.servo_xy.latency_s
    replayed_delayed = replayed
    if sim_cfg.servo.dead_time_s != dead_time:  # a simulator configured with it needs no second replay
        delayed_cfg = dataclasses.replace(sim_cfg, servo=dataclasses.replace(sim_cfg.servo, dead_time_s=dead_time))
        replayed_delayed = replay_forces(real_trials, delayed_cfg, scene)
    return SimCheck(
        ident.sim_overrides(),
        rest,
        _sideways(sideways_trials, cfg),
        _yaw(rotation_trials, cfg),
        _servo_fit(sideways_trials, "xy", cfg),
        _servo_fit(rotation_trials, "yaw", cfg),
        moving_share,
        sideways_s,
        rotation_s,
        _sideways(replayed, cfg),
        _servo_fit(replayed, "xy", cfg),
        _servo_fit(replayed, "yaw", cfg),
        dead_time,
        _sideways(replayed_delayed, cfg),
        _pushes(sideways_trials, cfg),
        _grip_offset(_trials(impedance_frames, cfg), cfg),
    )
