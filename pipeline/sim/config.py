"""Configuration of the MuJoCo testbed: frozen dataclasses with documented defaults.

Every physical value has a unit in its name's comment. The defaults follow the thesis
(sections 3.1–3.5, 4.5; Table 2, Table 21) and the kuka2016 README; the servo lag and the
sensor noise come from the real log (``pipeline identify``; the calibration table shows both).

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
    # The board's axis (its centre of mass and the person's grip H) lies this far below the
    # sensor's origin R along the flange's z (a gripper between flange and board), so a force
    # along the board also makes a Ty (ty = −d·fx) and a sideways one a Tx (tx = d·fy). Identified
    # from the real kuka2016 log (``pipeline identify``, DataRecord.txt sha256 7e9c32cc…): the
    # robust slope of Tx on Fy over ticks with |Fy| >= 3 N, 0.0707 m (R² 0.54, 2755 ticks); minus that of Ty on Fx gives 0.0681 m (R² 0.17: Ty also
    # carries the hand's lift). The sensor's site stays at R (pipeline/sim/scene.py).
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
    # Calibration the 2016 program applied online before the dead zone (kuka2016 README).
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
    that set-point. Below about 0.04 s the loop is unstable: Table 2's virtual mass (0.5 kg) is
    lighter than the board (2 kg) whose inertia the sensor feels too.

    Identified from the real kuka2016 log by ``pipeline identify`` (DataRecord.txt sha256
    7e9c32cc5914c6b354f8b59a64e509dcd5174e56e37184f87314988f6ce79503; see
    reports/tables/table_robot_identification.md): on x and y the lag 0.249 s after a dead time
    of 0.12 s (R² 0.877, against 0.844 with no dead time). The yaw fit of that log gave 1.90 s
    with R² 0.63 and a non-monotonic Tz–yaw-rate relation; with it a 180° rotation at the
    thesis' self-selected 0.34 rad/s would need ≈ 32 N·m, beyond the robot's 25 N·m torque
    limit (section 3.1), so the yaw lag is set to the x/y value instead.

    The dead time (``dead_time_s``: the destination is the measured pose + the admittance
    velocity of that long ago × dt) is OFF by default. With it the person model's hand spring
    and the robot's force-to-speed gain form a loop that rings or limit-cycles; the board's
    inertia is not the cause (its loop gain is at most m_board · fraction / m ≈ 0.16). Measured
    (seed 2016, hand stiffness fixed, robot held in one mode, 0.12 s): on x and y alone the
    last second of a trial moved at most 0.010 m/s at 200 N/m, 0.047 at 400, 0.079 at 600 and
    0.39 m/s at 800 N/m (a limit cycle); with yaw delayed as well, the yaw rate ended at
    0.45 rad/s at 400 N/m and above 1.2 rad/s at 600 and 800. With the default subject
    (650 N/m) and 0.12 s on x and y, the translation-mode training trials ended moving at a
    median 0.105 m/s (0.002 without), and of each trial's ticks labelled rest for more than
    1.5 s, on average 38 % moved faster than 2 cm/s (none without). The thesis collected its training data in that
    mode and reports no oscillation, so the simulator leaves the dead time out; the
    identification table shows what that costs (its "robot, the log's forces" rows, with the
    simulated robot as configured and with the identified dead time added).
    A first-order low-pass (0.16 s) on the force fits the log better still (R² 0.892, no dead
    time); it is not offered either: on every axis it destabilised the same loop (a held
    impedance trial kept turning at 0.62 rad/s after the person let go).
    """

    lag_s: float = 0.2491  # x and y (identified)
    lag_yaw_s: float = 0.2491  # yaw: the x/y value (the log's yaw fit is rejected, see above)
    dead_time_s: float = 0.0  # x and y; the log's 0.12 s is left out (see above)
    dead_time_yaw_s: float = 0.0
    physics_dt_s: float = 0.001  # MuJoCo timestep (1 kHz)
    bandwidth_hz: float = 40.0  # PD tracking of the set-point, critically damped
    flange_mass_kg: float = 1.0  # mass the servo moves besides the board (reflected arm inertia)
    flange_inertia_kg_m2: float = 0.01


@dataclass(frozen=True)
class SensorConfig:
    """The iiwa's external wrench estimate from joint torques, at R in the flange frame.

    ``kind``: ``"model"`` (offsets, noise, drift, Ty bias) or ``"perfect"`` (the true wrench plus
    the constant offsets only, so that the robot's and the ingest's calibration stay right).
    Offsets are ADDED by the sensor so that the kuka2016 calibration (Fx − 3.6, Fy + 3, Fz − 14.5)
    undoes them. The Ty bias is the inverse of the Running2HMMs joint-7 correction, with
    J7 = j7_at_zero_yaw + j7_per_yaw · yaw (J7 is published on /robot/joint_states).
    Noise per axis (fx, fy, fz in N; tx, ty, tz in N·m), three parts: white (``white_sd`` per
    100 Hz sample); smooth (stationary sd ``smooth_sd``: white noise through a critically damped
    second-order low-pass of time constant ``smooth_tau_s``); and a slow Ornstein–Uhlenbeck drift
    (``drift_sd``, ``drift_tau_s``). All identified from the still stretches of the real kuka2016
    log (DataRecord.txt sha256 7e9c32cc5914c6b354f8b59a64e509dcd5174e56e37184f87314988f6ce79503,
    ``pipeline identify``, :class:`pipeline.studies.identify_results.NoiseFit`): a least-squares fit of the
    model's expected autocovariance at 25 Hz lags 0–12 within stretches, tick-to-tick change and
    1-s window means; Fz from the unheld stretches only, since the held ones carry the person's
    share of the weight. The real noise is smooth, not white: tick-to-tick change sd 0.29 N (Fx),
    0.050 N·m (Ty) against a rest sd of 2.3 N and 0.42 N·m, lag-1 autocorrelation 0.92–0.97
    (25 Hz); the white part is at most a few percent of the variance. The drift is an offset
    that changes between still stretches but hardly within one (≤ 35 s): of the time constants
    tried (10, 30, 100, 300 s, one for all axes) 300 s fits best (summed residual 0.076, 0.11 at
    100 s, 0.87 at 10 s; the log is 5 min long, so anything longer fits alike).
    """

    kind: str = "model"
    offset: tuple[float, float, float, float, float, float] = (
        -CALIBRATION_2016_N["fx"], -CALIBRATION_2016_N["fy"], -CALIBRATION_2016_N["fz"], 0.0, 0.0, 0.0)
    # What the calibration leaves, on the horizontal forces (which a level board's weight does not
    # reach): the medians of the real log's still stretches nobody held (calibrated, contract frame).
    # Tz is left at 0 although the log gives 0.19 N·m: Tz has no dead zone, and with the simulated yaw
    # admittance a standing 0.19 N·m would turn an unheld board by 0.8 °/s (identification table: the
    # log's own yaw rate per Tz is 7x lower, unresolved).
    residual: tuple[float, float, float, float, float, float] = (2.879, 0.1645, 0.0, 0.0, 0.0, 0.0)
    # Rest scatter of the real log: total sd ≈ 2.3 N (Fx), 1.8 N (Fy), 0.7 N·m (Tz).
    white_sd: tuple[float, float, float, float, float, float] = (0.0, 0.1382, 0.1095, 0.02541, 0.02705, 0.004881)
    smooth_sd: tuple[float, float, float, float, float, float] = (0.9531, 0.8149, 2.034, 0.1288, 0.1826, 0.2687)
    smooth_tau_s: tuple[float, float, float, float, float, float] = (0.1174, 0.2035, 0.3783, 0.1854, 0.2217, 0.1718)
    drift_sd: tuple[float, float, float, float, float, float] = (2.253, 1.799, 0.7493, 0.247, 0.4157, 0.6792)
    drift_tau_s: float = 300.0
    # While the robot moves, the estimate vibrates. Found in the real kuka2016 logs: at rest
    # the 25 Hz roughness r = w[k] - (w[k-1] + w[k+1])/2 of Fx has an sd of 0.19 N, with the flange
    # moving faster than 5 cm/s 1.05 N (Fy 0.17 -> 0.88 N; DataRecord.txt, pipeline identify,
    # MotionVibration). It follows the motion, not the force: in the 100 Hz online log of the same
    # session (Results_SF.txt, fx and fy; a diagnostic, not a pipeline input) the 6-30 Hz band of Fx has
    # an sd of 0.005 N still and unheld, 0.085 N still and held, 0.14 N at 0.3-1 cm/s, 0.3 N at 1-3 cm/s
    # and 0.41-0.47 N above 3 cm/s at every force from 0-2 N to 16-40 N. It is not the board's inertia
    # (the tick-to-tick change of Fx and Fy does not correlate with that of the flange's acceleration from
    # the log's poses, |r| <= 0.17 at lags -3..3 ticks; 2 kg times that acceleration change would be 0.34 N
    # sd of Fy's 1.47 N) nor the hand (the rough part of Fy comes with 0.097 N*m of Tz per N, not the
    # lever's 0.571). It is a hump from 6 to 20 Hz with its maximum near 11 Hz (Results_SF.txt, moving
    # minus still spectrum): an AR(2) resonance at vibration_hz with half-power vibration_bandwidth_hz.
    # Its strength g = 1 - exp(-|v|/v0) with |v| the flange speed; v0 and the roughness excess fitted on
    # the log's ticks (pipeline identify); the sd below = sqrt(excess / the AR(2)'s roughness gain at 25 Hz,
    # pipeline.sim.sensor.vibration_sd_from_excess): at full motion its 6-30 Hz band has an sd of 0.62 N,
    # Results_SF's 0.56 N (mean spectrum). The yaw rate adds none: with a yaw term on top the fit gives it a
    # negative excess at every scale tried (0.005-0.1 rad/s), and at a given flange speed a faster J7 goes
    # with less roughness, not more. The shares in the other axes: the slopes of their roughness on Fx's
    # and Fy's over the moving ticks (the rest of their roughness is left to the hand).
    vibration_sd: tuple[float, float] = (0.7200, 0.6068)  # N at full motion: the source along x, along y
    vibration_hz: float = 11.0
    vibration_bandwidth_hz: float = 9.5
    vibration_speed_scale_m_s: float = 0.0151  # v0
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
    # hand force saturation: section 4.5 gives |F| mu = 9.13 N, sigma = 5.33 N over the interaction, so
    # pushes beyond about mu + 2 sigma (~20 N) are rare; the cap of the one-handed push is drawn around it.
    # That is the cap at the person's own speed: asked to go faster (Table 21's fast rotation, 0.76 rad/s,
    # 2.2x the self-selected 0.34), the person accepts a force, and a stretch before waiting, larger in
    # that proportion (pipeline.sim.person, Person._start_attempt). Measured (seed 2016, robot held in
    # rotation mode, the default run's person, cap 16.7 N): the ten fast-rotation trials made
    # 0.505 ± 0.035 rad/s with the cap and the waiting kept at the self-selected ones (p95 |F| at the
    # cap), 0.590 with only the cap scaled, 0.559 with only the waiting scaled, 0.702 ± 0.102 with both;
    # a 0.78 rad/s minimum-jerk turn through Table 2's yaw damping and the identified servo lag needs
    # ~29 N at the hand at its peak (p95, measured with no cap, no waiting, no sub-movements)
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
    # Effort and persistence. Real people finished every 2016 trial, in 6-12 s (section 4.5): an
    # attempt is given up only after a long time without progress; before that the person pushes
    # harder (the stretch at which the intention stops grows, saturating), and after a while
    # without progress relaxes briefly and retries from where the board is.
    patience_s: Range = (20.0, 40.0)  # time without progress along the path before giving up an attempt
    retry_after_s: Range = (2.5, 4.0)  # time without progress before relaxing and retrying
    relax_s: Range = (0.4, 1.0)  # how long the hand relaxes (follows the board) before a retry
    effort_rate_per_s: Range = (0.3, 0.8)  # growth rate of the effort while the board does not follow
    effort_cap: Range = (1.5, 2.5)  # largest effort: multiple of stall_extra_m the hand may get ahead
    # Across a session: the next attempt starts at this share of the extra effort that last got
    # the board going again (what the person perceived: the board moved after a harder push).
    learning: Range = (0.3, 0.7)
    # Intermittent control: the intention advances in sub-movements and the hand's equilibrium
    # point is corrected at 1-3 Hz (Miall, Weir & Stein 1993; Doeringer & Hogan 1998), so forces
    # are smooth and modulated within a second. Narrow-band (AR(2)) processes at submovement_hz.
    submovement_hz: Range = (1.0, 3.0)
    # relative sd of the intention's speed: intermittent, so deep (the real train windows' |Tz| varies
    # by half its mean within a second: window sd 2.2-2.6 N·m about 4-5 N·m; the hand-robot loop
    # resonates near 1.6 Hz, so more would ring)
    submovement_depth: Range = (0.5, 0.7)
    submovement_bandwidth_hz: float = 1.0
    correction_sd_m: Range = (0.001, 0.003)  # sd of the equilibrium point's horizontal corrections per axis
    vertical_correction_share: float = 0.3  # the vertical corrections' force, relative to the horizontal ones
    # One-handed grasp: the hand's force along the board follows the forearm, which slopes up from
    # the hand, so a pull towards the person lifts and a push presses down (vertical = slope × along).
    forearm_slope: Range = (0.03, 0.11)
    # Share of the hand's stretch along the board's own axis that the person keeps: a sideways move
    # or a turn does not pull the board along itself (else, in rotation mode, where Fx is not
    # masked, the hand drags the robot to its workspace limit while trying to translate)
    along_board_share: Range = (0.1, 0.3)
    # The one-handed grasp while the board moves, from the kuka2016 train windows' means (train split;
    # pipeline.studies.calibration.grasp_from_windows, the calibration table recomputes them): turning it, the
    # person pushes the board towards the robot's grip as well as around it (they stand off the circle
    # their hand travels), by this share of the hand's sideways force (rotation windows: mean Fx falls
    # by 1.17 N per N·m of |mean Tz|, × the 0.571 m lever: 0.67); moving it either way, they pull it
    # towards themselves (mean Fx at |Tz| → 0: 3.9 N in both intents, 2.9 N of it the sensor's
    # residual: 1.0 N). Without the residual the push towards the grip passes the ±3 N dead zone and
    # drags R 15 cm in rotation mode (the thesis' R stood); with it, the unheld robot creeps when the
    # drift adds to it.
    rotation_inward_share: Range = (0.55, 0.75)
    moving_pull_n: Range = (0.7, 1.3)
    # Moving the board, the person carries more of its weight than when holding it still (the log's
    # still Fz gives the 0.49 share of weight_share), and more still translating it: extra vertical force
    # at the hand while moving (moving_lift, both intents) and while translating (translation_lift, on
    # top). Fitted so that the simulated windows' level of Ty matches the kuka2016 train windows' (median
    # window mean Ty: rotation +0.03, translation -1.24 N·m), on subjects cal1..cal5 at seed 2016 (the
    # rotation- and translation-mode training campaigns, modes balanced): with no moving lift and the old
    # 2.0 N translation lift, +0.19 and -0.68; each newton of moving_lift lowers them by 0.49 and 0.59 N·m,
    # each of translation_lift the translation windows' by 0.47 (measured in the simulation; not the
    # 0.571 m lever), so moving_lift 0.33 N and translation_lift 2.78 N, which give +0.04 and -1.26.
    # `pipeline fit-lift` redoes the fit in every run (its JSON and the calibration table).
    # (Through the lever alone the windows' Ty drop from rotation to translation gave 1.9 N.) Without the
    # two lifts the simulated Ty level was the weight share's: over 9 seeds x 8 cross-subject
    # people, the share went with real->sim and sim->real (Spearman +0.31, +0.46) more than any other
    # drawn parameter, and matched the real level only at 0.51-0.55. Ranges: the old spread about them.
    translation_lift_n: Range = (2.28, 3.28)
    moving_lift_n: Range = (0.08, 0.58)
    # While moving, the weight the hand carries sways slowly (relative sd, low-pass with time constant
    # lift_sway_tau_s). Fitted on the real kuka2016 log (DataRecord.txt, calibrated Ty, stretches where
    # the flange translates faster than 5 cm/s with |yaw rate| < 0.05 rad/s): there Ty varies with Fz
    # (within 1 s, r = +0.50; the slopes Ty on Fz and back 0.21 and 0.85 m bracket the 0.57 m lever:
    # the hand's vertical force), and its window rms grows with the window length as a slow process
    # does: 0.18, 0.24, 0.32, 0.37, 0.46, 0.54, 0.62, 0.67, 0.72 N·m over 4, 6, 9, 12, 18, 25, 37, 50,
    # 75 ticks, where the simulation with (0.05, 0.12) and 0.4 s gave 0.17 ... 0.39 (25) ... 0.53 (seed
    # 2016, translation mode). The rest of the simulated curve (the sway's share taken out) plus an AR(1)
    # sway fitted in log-variance: sd 1.07 N·m at the grip (1.9 N at H, 0.19 of the 9.6 N carried),
    # time constant 1.5 s (rms log residual 0.11; 0.23 with the time constant kept at 0.4 s). The range
    # keeps the old spread around it (rms of the uniform draw = 0.19).
    lift_sway: Range = (0.11, 0.26)
    lift_sway_tau_s: float = 1.5
    # share of the board's weight the hand carries: in the kuka2016 log the calibrated Fz at rest is
    # -0.39 N with the hand on the board and +9.30 N once it lets go (medians of the still ticks),
    # so the hand carried 9.7 N of the board's 19.6 N: 0.49; subjects are drawn around it
    weight_share: Range = (0.44, 0.54)
    tremor_hz: Range = (8.0, 12.0)
    # 8-12 Hz tremor as it reaches the wrench estimate: the real train windows' tick-to-tick change of
    # Ty (median 0.15 N·m, the sensor's rest share 0.05) leaves room for a few hundredths of a newton
    # at the hand, not the 1-3 % of the force measured at a fingertip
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
    # Training campaigns collect data (section 3.3.2: "the person intends to do rotation and
    # translation actions while the robot is running in rotation mode"): the person moves once
    # along the path and stops when the board has not followed for this long, instead of
    # persisting as in a task they must complete (the subject's patience_s, closed-loop trials).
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
