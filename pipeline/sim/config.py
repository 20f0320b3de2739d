"""Configuration of the MuJoCo testbed: frozen dataclasses with documented defaults.

Every physical value has its unit in its comment, with a few words on where the value comes from:
the thesis (sections 3.1–3.5, 4.5; Table 2, Table 21), the kuka2016 README, or the real log
(``pipeline identify``; the calibration table shows those). How each value was chosen (the fits,
the alternatives tried, the numbers from the log) is in docs/calibration.md, by section.

``sim_config_from_dict`` turns the ``sim:`` section of ``workflow/config.yaml`` into a
:class:`SimConfig`; nested mappings mirror the dataclasses (``board``, ``robot``, ``servo``,
``sensor``, ``person``, ``protocol``, ``output``), and unknown keys are refused.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field

from pipeline.core.config import config_hash
from pipeline.core.errors import ConfigError
from pipeline.core.thesis import BOARD_LENGTH_M, BOARD_MASS_KG, CALIBRATION_2016_N

Range = tuple[float, float]


@dataclass(frozen=True)
class BoardConfig:
    """The weighted wood board of section 3.5: R at one end (robot), H at the other (person)."""

    length_m: float = BOARD_LENGTH_M  # grip-to-grip lever L; the board is 571 mm long
    width_m: float = 0.089
    thickness_m: float = 0.050
    mass_kg: float = BOARD_MASS_KG
    height_m: float = 0.625  # height of R above the base (the real log's Z ≈ 625 mm)
    # m: the board's axis (centre of mass, grip H) below the sensor's origin R along the flange's z;
    # identified from the real log (Tx on Fy, pipeline identify); docs/calibration.md
    grip_offset_m: float = 0.0707


@dataclass(frozen=True)
class RobotConfig:
    """Admittance law of section 3.2 (Table 2, eqs. 15–19) and the limits of section 3.1."""

    m_x: float = 0.5  # kg
    b_x: float = 2.0  # kg/s
    m_y: float = 0.5  # kg
    b_y: float = 2.0  # kg/s
    i_z: float = 0.08  # kg·m²
    c_z: float = 0.5  # kg·m²/s
    dead_zone_n: float = 3.0  # on calibrated Fx and Fy, none on Tz (Fig. 18)
    control_hz: float = 100.0  # SmartServo destination updates; the admittance Euler step
    max_speed_m_s: float = 1.5  # end-effector speed limit (section 3.1)
    # N: calibration the 2016 program applied online before the dead zone (kuka2016 README).
    calibration_fx: float = CALIBRATION_2016_N["fx"]
    calibration_fy: float = CALIBRATION_2016_N["fy"]
    calibration_fz: float = CALIBRATION_2016_N["fz"]
    # Workspace of R in the base frame around the home pose (m, rad); the destination is clamped.
    workspace_x: Range = (-0.45, 0.45)
    workspace_y: Range = (-0.6, 0.6)
    workspace_yaw: Range = (-3.0, 3.0)


@dataclass(frozen=True)
class ServoConfig:
    """Position servo that executes the destinations (like the iiwa's SmartServo).

    Every control period the program sets destination = MEASURED pose + admittance velocity × dt
    (the 2016 program's ``destFrame.setParent(curPose)``); the servo's set-point approaches the
    destination as a first-order lag with time constant ``lag_s`` (so each step is executed
    only partly: a fraction 1 − exp(−dt/lag_s) per period), and a stiff PD joint servo tracks
    that set-point. With a dead time the destination uses the admittance velocity of that long ago.
    """

    lag_s: float = 0.2491  # s, x and y: identified from the real log (pipeline identify); docs/calibration.md
    lag_yaw_s: float = 0.2491  # s, yaw: the x/y value (the log's yaw fit is rejected, docs/calibration.md)
    dead_time_s: float = 0.0  # s, x and y; the log's 0.12 s is left out (docs/calibration.md)
    dead_time_yaw_s: float = 0.0  # s, yaw
    physics_dt_s: float = 0.001  # MuJoCo timestep (1 kHz)
    bandwidth_hz: float = 40.0  # PD tracking of the set-point, critically damped
    flange_mass_kg: float = 1.0  # mass the servo moves besides the board (reflected arm inertia)
    flange_inertia_kg_m2: float = 0.01


@dataclass(frozen=True)
class SensorConfig:
    """The iiwa's external wrench estimate from joint torques, at R in the flange frame.

    ``kind``: ``"model"`` (offsets, noise, drift, Ty bias, vibration) or ``"perfect"`` (the true
    wrench plus the constant offsets only, so that the robot's and the ingest's calibration stay
    right). Offsets are ADDED by the sensor so that the kuka2016 calibration undoes them. The Ty
    bias is the inverse of the Running2HMMs joint-7 correction, with
    J7 = j7_at_zero_yaw + j7_per_yaw · yaw (J7 is published on /robot/joint_states). Noise per axis
    (fx, fy, fz in N; tx, ty, tz in N·m), three parts: white (``white_sd`` per 100 Hz sample); smooth
    (stationary sd ``smooth_sd``: white noise through a critically damped second-order low-pass of
    time constant ``smooth_tau_s``); and a slow Ornstein–Uhlenbeck drift (``drift_sd``,
    ``drift_tau_s``). While the flange moves the estimate vibrates: an AR(2) resonance per horizontal
    axis, scaled by 1 − exp(−|v|/v0) with |v| the flange speed, passed into the other axes.
    """

    kind: str = "model"
    # N, N·m: the negation of the kuka2016 README's calibration (fx fy fz tx ty tz)
    offset: tuple[float, float, float, float, float, float] = (
        -CALIBRATION_2016_N["fx"],
        -CALIBRATION_2016_N["fy"],
        -CALIBRATION_2016_N["fz"],
        0.0,
        0.0,
        0.0,
    )
    # N, N·m: what the calibration leaves on Fx, Fy (medians of the real log's unheld still
    # stretches; Tz left at 0, docs/calibration.md)
    residual: tuple[float, float, float, float, float, float] = (2.879, 0.1645, 0.0, 0.0, 0.0, 0.0)
    # Noise parts (N, N·m; time constants in s), fitted on the real log's still stretches
    # (pipeline identify, NoiseFit); docs/calibration.md
    white_sd: tuple[float, float, float, float, float, float] = (0.0, 0.1382, 0.1095, 0.02541, 0.02705, 0.004881)
    smooth_sd: tuple[float, float, float, float, float, float] = (0.9531, 0.8149, 2.034, 0.1288, 0.1826, 0.2687)
    smooth_tau_s: tuple[float, float, float, float, float, float] = (0.1174, 0.2035, 0.3783, 0.1854, 0.2217, 0.1718)
    drift_sd: tuple[float, float, float, float, float, float] = (2.253, 1.799, 0.7493, 0.247, 0.4157, 0.6792)
    drift_tau_s: float = 300.0  # s: the best of the time constants tried on the log (docs/calibration.md)
    # Vibration while the flange moves: v0 and the excess fitted on the real log (pipeline identify,
    # MotionVibration), the spectrum from Results_SF.txt (a diagnostic); docs/calibration.md
    vibration_sd: tuple[float, float] = (0.7200, 0.6068)  # N at full motion: the source along x, along y
    vibration_hz: float = 11.0  # Hz, the resonance (the log's hump 6-20 Hz, maximum near 11 Hz)
    vibration_bandwidth_hz: float = 9.5  # Hz, half-power width of the resonance
    vibration_speed_scale_m_s: float = 0.0151  # v0
    # shares of the x and y sources in fx fy fz tx ty tz (slopes of each axis' roughness over moving ticks)
    vibration_from_fx: tuple[float, float, float, float, float, float] = (1.0, 0.0, -0.2919, 0.0023, 0.0648, -0.0015)
    vibration_from_fy: tuple[float, float, float, float, float, float] = (0.0, 1.0, 0.0126, -0.0394, 0.0011, 0.0967)
    ty_bias: str = "running2hmms"  # or "none"
    j7_at_zero_yaw: float = 0.144  # rad (the real log's J7 at its start)
    j7_per_yaw: float = -1.0  # the real flange's z points down, so a CCW yaw turns J7 negative


@dataclass(frozen=True)
class PersonConfig:
    """The human partner: ranges from which a subject's parameters are drawn (uniform).

    A subject's parameters come from the seed and the subject id only; each trial then
    varies them by ``trial_jitter`` (relative sd) and draws its intended speed from Table 21.
    """

    stiffness_n_m: Range = (200.0, 800.0)  # arm endpoint stiffness
    damping_n_s_m: Range = (5.0, 30.0)
    # N, hand force cap at the person's own speed, around section 4.5's |F| mu + 2 sigma (scaled up
    # for a faster attempt, pipeline.sim.person); docs/calibration.md
    max_force_n: Range = (15.0, 25.0)
    wrist_stiffness_nm_rad: Range = (2.0, 6.0)
    wrist_damping_nm_s_rad: float = 0.3
    wrist_max_nm: Range = (1.0, 3.0)  # one-handed grasp: little torque
    delay_s: Range = (0.10, 0.20)  # visual perception delay
    # Seen with the delay: the hand's stretch ahead of the board end H slows the intention
    # (waiting); progress along the path (m of H travel: the grip's displacement on a
    # translation, lever × turn on a rotation) restarts the patience when it grows by a tolerance.
    tolerance_m: Range = (0.02, 0.04)  # stretch the person ignores; progress that counts
    stall_extra_m: Range = (0.05, 0.10)  # stretch beyond tolerance at which the intention stops
    # A translation keeps the board's angle: this much of lever × |turn| counts against its progress.
    translation_yaw_weight: float = 0.5
    # Effort and persistence (real people finished every 2016 trial, section 4.5; docs/calibration.md)
    patience_s: Range = (20.0, 40.0)  # time without progress along the path before giving up an attempt
    retry_after_s: Range = (2.5, 4.0)  # time without progress before relaxing and retrying
    relax_s: Range = (0.4, 1.0)  # how long the hand relaxes (follows the board) before a retry
    effort_rate_per_s: Range = (0.3, 0.8)  # growth rate of the effort while the board does not follow
    effort_cap: Range = (1.5, 2.5)  # largest effort: multiple of stall_extra_m the hand may get ahead
    # the next attempt starts at this share of the extra effort that last got the board going again
    learning: Range = (0.3, 0.7)
    # Intermittent control: sub-movements and equilibrium-point corrections at 1-3 Hz (Miall, Weir &
    # Stein 1993; Doeringer & Hogan 1998), narrow-band (AR(2)) processes at submovement_hz
    submovement_hz: Range = (1.0, 3.0)
    # relative sd of the intention's speed, from the real train windows' |Tz| modulation (docs/calibration.md)
    submovement_depth: Range = (0.5, 0.7)
    submovement_bandwidth_hz: float = 1.0
    correction_sd_m: Range = (0.001, 0.003)  # sd of the equilibrium point's horizontal corrections per axis
    vertical_correction_share: float = 0.3  # the vertical corrections' force, relative to the horizontal ones
    # One-handed grasp: vertical force = slope × force along the board (the forearm slopes up from the hand).
    forearm_slope: Range = (0.03, 0.11)
    # share of the hand's stretch along the board's own axis that the person keeps (docs/calibration.md)
    along_board_share: Range = (0.1, 0.3)
    # The grasp while the board moves, from the kuka2016 train windows' means (train split;
    # pipeline.studies.calibration.grasp_from_windows): the push towards the robot's grip as a share of
    # the hand's sideways force when turning, and the pull towards the person (N); docs/calibration.md
    rotation_inward_share: Range = (0.55, 0.75)
    moving_pull_n: Range = (0.7, 1.3)
    # N: extra vertical force at the hand while translating (on top) and while moving (both intents),
    # fitted to the kuka2016 train windows' Ty level (pipeline fit-lift redoes it); docs/calibration.md
    translation_lift_n: Range = (2.28, 3.28)
    moving_lift_n: Range = (0.08, 0.58)
    # slow sway of the carried weight while moving (relative sd; time constant in s), fitted on the
    # real log's Ty while translating; docs/calibration.md
    lift_sway: Range = (0.11, 0.26)
    lift_sway_tau_s: float = 1.5
    # share of the board's weight the hand carries: the real log's still Fz, hand on vs let go (0.49);
    # docs/calibration.md
    weight_share: Range = (0.44, 0.54)
    tremor_hz: Range = (8.0, 12.0)
    # N: 8-12 Hz tremor as it reaches the wrench estimate, as the train windows' Ty tick-to-tick change
    # allows (docs/calibration.md)
    tremor_base_n: Range = (0.01, 0.03)
    tremor_gain: Range = (0.002, 0.006)  # tremor amplitude per newton of hand force
    left_hand_scale: Range = (0.8, 1.0)  # stiffness/damping of the non-dominant hand
    speed_factor_sd: float = 0.08  # subject's speed preference around Table 21 (relative)
    trial_jitter: float = 0.08  # relative sd of stiffness, damping, delay between trials


@dataclass(frozen=True)
class ProtocolConfig:
    """Paths and campaigns of section 3.5 (speeds of Table 21: mean, sd)."""

    translation_m: float = 0.60
    rotation_rad: float = 3.141592653589793  # 180°
    combined_rotation_rad: float = 2.356194490192345  # 135°
    speed_rotation: Range = (0.34, 0.05)  # rad/s, self-selected
    speed_translation: Range = (0.1583, 0.0173)  # m/s, self-selected
    speed_fast_rotation: Range = (0.76, 0.04)  # rad/s
    speed_slow_translation: Range = (0.0742, 0.0058)  # m/s
    pause_s: Range = (1.0, 3.0)  # rest between attempts and before/after a trial
    subjects: tuple[str, ...] = ("s01",)  # one person, as in the thesis
    eval_trials: int = 10  # per task of the closed-loop evaluation; half in each direction
    fixed_trials: int = 10  # per fixed-mode campaign (fast_rotation, slow_translation); half in each direction
    train_trials_per_intent: int = 8  # per training campaign (robot mode)
    train_attempts_per_trial: int = 6  # alternating directions
    done_settle_s: float = 3.0  # after the path's end, wait at most this long for the board
    # s: in a training campaign (data collection, section 3.3.2) an attempt stops once the board has not
    # followed for this long; the closed-loop tasks use the subject's patience_s (docs/calibration.md)
    train_patience_s: Range = (2.5, 4.0)


@dataclass(frozen=True)
class OutputConfig:
    """What a trial file carries; wrench and pose are always at the control rate."""

    aux_rate_hz: float = 25.0  # /human/wrench, /object/pose, /robot/joint_states


@dataclass(frozen=True)
class SimConfig:
    board: BoardConfig = field(default_factory=BoardConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    servo: ServoConfig = field(default_factory=ServoConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    person: PersonConfig = field(default_factory=PersonConfig)
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    def __post_init__(self):
        _check(self)

    def to_dict(self) -> dict:
        """Plain JSON-able form (tuples as lists), the inverse of :func:`sim_config_from_dict`."""
        return _plain(dataclasses.asdict(self))

    def hash(self) -> str:
        return config_hash(self.to_dict())


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _check(cfg: SimConfig) -> None:
    def bad(where: str, problem: str):
        raise ConfigError("config", f"sim.{where}", problem)

    if cfg.sensor.kind not in ("model", "perfect"):
        bad("sensor.kind", f"expected 'model' or 'perfect', got {cfg.sensor.kind!r}")
    if cfg.sensor.ty_bias not in ("running2hmms", "none"):
        bad("sensor.ty_bias", f"expected 'running2hmms' or 'none', got {cfg.sensor.ty_bias!r}")
    for name in ("offset", "residual", "white_sd", "smooth_sd", "smooth_tau_s", "drift_sd"):
        if len(getattr(cfg.sensor, name)) != 6:
            bad(f"sensor.{name}", f"expected 6 values (fx fy fz tx ty tz), got {getattr(cfg.sensor, name)!r}")
    for name in ("vibration_from_fx", "vibration_from_fy"):
        if len(getattr(cfg.sensor, name)) != 6:
            bad(f"sensor.{name}", f"expected 6 values (fx fy fz tx ty tz), got {getattr(cfg.sensor, name)!r}")
    if len(cfg.sensor.vibration_sd) != 2 or min(cfg.sensor.vibration_sd) < 0:
        bad("sensor.vibration_sd", f"expected 2 values >= 0 (x, y), got {cfg.sensor.vibration_sd!r}")
    for name in ("vibration_hz", "vibration_bandwidth_hz", "vibration_speed_scale_m_s"):
        if getattr(cfg.sensor, name) <= 0:
            bad(f"sensor.{name}", f"expected > 0, got {getattr(cfg.sensor, name)}")
    if min(cfg.sensor.smooth_tau_s) <= 0:
        bad("sensor.smooth_tau_s", f"expected time constants > 0 s, got {list(cfg.sensor.smooth_tau_s)}")
    if cfg.sensor.drift_tau_s <= 0:
        bad("sensor.drift_tau_s", f"expected > 0 s, got {cfg.sensor.drift_tau_s}")
    steps = cfg.servo.physics_dt_s * cfg.robot.control_hz
    if cfg.servo.physics_dt_s <= 0 or abs(1 / steps - round(1 / steps)) > 1e-9:
        bad("servo.physics_dt_s", f"expected a positive step dividing the control period, got {cfg.servo.physics_dt_s}")
    if cfg.servo.physics_dt_s > 0.001:
        bad("servo.physics_dt_s", f"expected 1 kHz physics or finer, got {cfg.servo.physics_dt_s} s")
    for name in ("lag_s", "lag_yaw_s"):
        if getattr(cfg.servo, name) < 0:
            bad(f"servo.{name}", f"expected >= 0 s, got {getattr(cfg.servo, name)}")
    for name in ("dead_time_s", "dead_time_yaw_s"):
        periods = getattr(cfg.servo, name) * cfg.robot.control_hz
        if periods < 0 or abs(periods - round(periods)) > 1e-6:
            bad(f"servo.{name}", f"expected a whole number of control periods (>= 0 s), got {getattr(cfg.servo, name)}")
    if round(cfg.robot.control_hz) % 25 != 0:
        bad("robot.control_hz", f"expected a multiple of the 25 Hz recognizer rate, got {cfg.robot.control_hz}")
    aux = cfg.output.aux_rate_hz
    if aux <= 0 or abs(cfg.robot.control_hz / aux - round(cfg.robot.control_hz / aux)) > 1e-9:
        bad("output.aux_rate_hz", f"expected a divisor of robot.control_hz ({cfg.robot.control_hz}), got {aux}")
    for name in ("m_x", "b_x", "m_y", "b_y", "i_z", "c_z", "max_speed_m_s"):
        if getattr(cfg.robot, name) <= 0:
            bad(f"robot.{name}", f"expected > 0, got {getattr(cfg.robot, name)}")
    person = cfg.person
    for f in dataclasses.fields(person):
        value = getattr(person, f.name)
        if f.name.endswith("_weights"):
            if min(value) < 0:
                bad(f"person.{f.name}", f"expected non-negative weights, got {list(value)}")
        elif isinstance(value, tuple) and (len(value) != 2 or value[0] > value[1] or value[0] < 0):
            bad(f"person.{f.name}", f"expected a range [low, high] with 0 <= low <= high, got {list(value)}")
    if not cfg.protocol.subjects:
        bad("protocol.subjects", "expected at least one subject id")
    for name in ("eval_trials", "fixed_trials"):
        n = getattr(cfg.protocol, name)
        if n < 2 or n % 2:
            bad(f"protocol.{name}", f"expected an even number >= 2, got {n}")
    for name in ("train_trials_per_intent", "train_attempts_per_trial"):
        if getattr(cfg.protocol, name) < 1:
            bad(f"protocol.{name}", f"expected a positive number, got {getattr(cfg.protocol, name)}")
    if len(set(cfg.protocol.subjects)) != len(cfg.protocol.subjects):
        bad("protocol.subjects", f"expected distinct subject ids, got {list(cfg.protocol.subjects)}")


def _convert(value, kind, where: str):
    origin = typing.get_origin(kind)
    if dataclasses.is_dataclass(kind):
        if not isinstance(value, dict):
            raise ConfigError("config", where, f"expected a mapping, got {value!r}")
        return _from_dict(kind, value, where)
    if origin is tuple:
        args = typing.get_args(kind)
        if not isinstance(value, (list, tuple)):
            raise ConfigError("config", where, f"expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError("config", where, f"expected {len(args)} values, got {list(value)}")
        return tuple(_convert(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError("config", where, f"expected a number, got {value!r}")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError("config", where, f"expected an integer, got {value!r}")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError("config", where, f"expected a string, got {value!r}")
        return value
    raise TypeError(f"unsupported config type {kind} at {where}")  # a bug, not bad input


def _from_dict(cls, d: dict, where: str):
    hints = typing.get_type_hints(cls, globalns={**globals(), "Range": Range})
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ConfigError("config", where, f"unknown keys {unknown} (expected among {sorted(names)})")
    return cls(**{k: _convert(v, hints[k], f"{where}.{k}") for k, v in d.items()})


def sim_config_from_dict(d: dict | None) -> SimConfig:
    """Build a :class:`SimConfig` from the ``sim:`` config section (missing keys take defaults).

    Raises :class:`~pipeline.core.errors.ConfigError` naming the key ("sim.sensor.white_sd") on a
    wrong type, a wrong length, an unknown key or an invalid value.
    """
    return _from_dict(SimConfig, dict(d or {}), "sim")
