"""Where every value of the simulated person and sensor comes from.

One row per parameter: the value the simulation runs with, its source (the real 2016 log through
``pipeline identify``, the kuka2016 training windows, a published fact of the thesis, the motor
control literature, or a modelling choice), and, where the recordings give it, the value they give
and whether the one in use agrees. The check is one way: the simulator's defaults were set from
these sources; nothing here feeds back into a run, and the closed-loop and selection tables
(results) are never a source.

The kuka2016 windows serve only through their train split (the seeded 2:1 split, or every line of
the training files when held-out files are given): the test split is the validation's. Some of the
windows were cut from the DataRecord log, so ``pipeline identify`` leaves the log's ticks in the test
split's windows out (its JSON's ``left_out``); the rows say so.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.core.catalog import TICK_S
from pipeline.core.config import AXES
from pipeline.core.errors import PipelineError
from pipeline.core.thesis import THESIS_FORCE
from pipeline.studies.identify_estimators import smooth_autocorrelation
from pipeline.studies.identify_results import RESIDUAL_AXES
from pipeline.studies.identify_table import carried_share
from pipeline.io.sequences import SequenceSet, read_sequences
from pipeline.sim.config import SimConfig
from pipeline.core.tables import Table, write_table


@dataclass(frozen=True)
class Evidence:
    """What the recordings say: the identification document, the real training windows and the lift fit
    through the simulation (:func:`fit_lift`; any may be absent)."""

    identification: dict | None
    real: SequenceSet | None
    lift: dict | None = None


def _range(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (tuple, list)) and len(value) == 2 and all(isinstance(v, (int, float)) for v in value):
        return f"{value[0]:g}–{value[1]:g}"
    if isinstance(value, (tuple, list)):
        return ", ".join(f"{v:.4g}" for v in value)
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _inside(value, fitted: float, rel: float = 0.25) -> str:
    """'yes' when ``fitted`` lies in the range ``value`` (or within ``rel`` of a single value)."""
    if not math.isfinite(fitted):
        return ""
    if isinstance(value, (tuple, list)) and len(value) == 2:
        return "yes" if value[0] <= fitted <= value[1] else "no"
    return "yes" if abs(value - fitted) <= rel * max(abs(fitted), 1e-12) else "no"


def _model(ev: Evidence) -> dict | None:
    if ev.identification is None:
        return None
    return ev.identification["identification"]["rest"].get("model")


def _noise(kind: str, axis: int) -> Callable[[Evidence], float]:
    def fitted(ev: Evidence) -> float:
        model = _model(ev)
        if axis == AXES.index("fz") and ev.identification is not None:
            # Fz from the stretches nobody held (the held ones carry the person's share of the weight)
            model = ev.identification["identification"]["rest"].get("unheld_model") or model
        return float(model[kind][axis]) if model else math.nan

    return fitted


def _grip(ev: Evidence) -> float:
    return float(ev.identification["identification"]["grip"]["offset_m"]) if ev.identification else math.nan


def _servo_lag(ev: Evidence) -> float:
    return float(ev.identification["identification"]["servo_xy"]["lag_s"]) if ev.identification else math.nan


def _weight_share(cfg: SimConfig) -> Callable[[Evidence], float]:
    def fitted(ev: Evidence) -> float:
        if ev.identification is None:
            return math.nan
        rest = ev.identification["identification"]["rest"]
        held, unheld = rest.get("held_fz_n"), rest.get("unheld_fz_n")
        if held is None or unheld is None:
            return math.nan
        return carried_share(held, unheld, cfg.board.mass_kg)

    return fitted


def _vibration(cfg: SimConfig, key: str, index: int = 0) -> Callable[[Evidence], float]:
    """A value of the identification's motion vibration (pipeline.studies.identify_results.MotionVibration), as the config holds it."""

    def fitted(ev: Evidence) -> float:
        found = ev.identification["identification"].get("vibration") if ev.identification else None
        if not found:
            return math.nan
        if key == "vibration_sd":
            from pipeline.sim.sensor import vibration_sd_from_excess

            return vibration_sd_from_excess(cfg.sensor, float(found["excess"][index]), 1.0 / cfg.robot.control_hz)
        if key == "speed_scale_m_s":
            return float(found[key])
        return float(found[key][index])

    return fitted


def train_windows(real: SequenceSet) -> np.ndarray:
    """Every real window of the train split, (n, L, F): the only real windows calibration may use."""
    return np.concatenate(list(train_windows_by_intent(real).values()))


def forearm_slope_from_windows(windows: np.ndarray, features: tuple[str, ...], grip_offset_m: float, lever_m: float) -> float:
    """The forearm's vertical share of the force along the board, from the real windows' ty–fx coupling.

    Inside a window, ty = −(d + slope · L) · fx (the grip offset d below the sensor, and the hand's
    lift of slope × its pull at the lever L): the pooled within-window least-squares slope of ty on
    fx, less d, over L.
    """
    ty, fx = windows[..., features.index("ty")], windows[..., features.index("fx")]
    ty = ty - ty.mean(axis=1, keepdims=True)
    fx = fx - fx.mean(axis=1, keepdims=True)
    slope = float(np.sum(ty * fx) / np.sum(fx * fx))
    return (-slope - grip_offset_m) / lever_m


def _forearm(cfg: SimConfig) -> Callable[[Evidence], float]:
    def fitted(ev: Evidence) -> float:
        if ev.real is None or not {"ty", "fx"} <= set(ev.real.features):
            return math.nan
        return forearm_slope_from_windows(train_windows(ev.real), ev.real.features, cfg.board.grip_offset_m, cfg.board.length_m)

    return fitted


def train_windows_by_intent(real: SequenceSet) -> dict[str, np.ndarray]:
    """The train split's windows per intent, (n, L, F) each."""
    conditions = sorted(set(real.frame["condition"].to_list()))
    return {intent: real.select(conditions=conditions, split="train", intent=intent) for intent in ("rotation", "translation")}


@dataclass(frozen=True)
class Grasp:
    """The one-handed grasp while the board moves, read off the real windows' means (docs/calibration.md)."""

    rotation_inward_share: float  # push towards the grip per newton of sideways force, turning
    moving_pull_n: float  # pull towards the person while moving


def grasp_from_windows(by_intent: dict[str, np.ndarray], features: tuple[str, ...], lever_m: float, residual_fx_n: float) -> Grasp:
    """Lines through the windows' means against |mean Tz| (how hard the board is pushed sideways).

    Turning: mean Fx = a − s·|mean Tz|, and |Tz| = lever × sideways force, so the inward share is
    s × lever. At |Tz| → 0 both intents' Fx is the pull plus the sensor's residual: their mean
    intercept less ``residual_fx_n``. (The hand's lift while moving is fitted through the simulation
    instead: :func:`ty_levels`.)
    """
    tz_i, fx_i = (features.index(f) for f in ("tz", "fx"))
    lines = {}
    for intent, windows in by_intent.items():
        means = windows.mean(axis=1)
        push = np.abs(means[:, tz_i])
        if len(push) < 3 or np.ptp(push) == 0:  # no line through one |Tz|
            return Grasp(math.nan, math.nan)
        lines[intent] = np.polyfit(push, means[:, fx_i], 1)
    fx_rot, fx_tra = lines["rotation"], lines["translation"]
    return Grasp(rotation_inward_share=float(-fx_rot[0] * lever_m), moving_pull_n=float((fx_rot[1] + fx_tra[1]) / 2 - residual_fx_n))


def ty_levels(by_intent: dict[str, np.ndarray], features: tuple[str, ...]) -> dict[str, float]:
    """Median window mean Ty per intent: the level that person.moving_lift_n and translation_lift_n were fitted to."""
    i = features.index("ty")
    return {intent: float(np.median(windows[..., i].mean(axis=1))) for intent, windows in by_intent.items()}


def _lift_source(real: SequenceSet | None) -> str:
    if real is None or "ty" not in real.features:
        return "kuka2016 training windows (train split): median window mean Ty (no real windows here)"
    levels = ty_levels(train_windows_by_intent(real), real.features)
    return (
        "kuka2016 training windows (train split): the simulated windows' median window mean Ty matched to theirs, "
        f"rotation {levels['rotation']:+.2f} / translation {levels['translation']:+.2f} N·m, with "
        "person.moving_lift_n and person.translation_lift_n together (pipeline fit-lift: a fit through the "
        "simulation, its own people; the fitted centre is shown)"
    )


def _grasp(cfg: SimConfig, name: str) -> Callable[[Evidence], float]:
    def fitted(ev: Evidence) -> float:
        if ev.real is None or not {"ty", "tz", "fx"} <= set(ev.real.features):
            return math.nan
        grasp = grasp_from_windows(
            train_windows_by_intent(ev.real), ev.real.features, cfg.board.length_m, cfg.sensor.residual[AXES.index("fx")]
        )
        return getattr(grasp, name)

    return fitted


def _residual(axis: int) -> Callable[[Evidence], float]:
    def fitted(ev: Evidence) -> float:
        if ev.identification is None:
            return math.nan
        medians = ev.identification["identification"]["rest"].get("unheld_median") or ()
        return float(medians[axis]) if len(medians) > axis else math.nan

    return fitted


def window_modulation(real: SequenceSet | None) -> tuple[str, str]:
    """Two statistics of the train split the sub-movements and the tremor were chosen against (as text):
    the median of Tz's window sd over its |window mean|, and the median mean |tick-to-tick change| of Ty."""
    if real is None or not {"ty", "tz"} <= set(real.features):
        return "(no real windows)", "(no real windows)"
    windows = train_windows(real)
    ty, tz = windows[..., real.features.index("ty")], windows[..., real.features.index("tz")]
    ratio = np.median(tz.std(axis=1) / np.maximum(np.abs(tz.mean(axis=1)), 1e-9))
    step = np.median(np.abs(np.diff(ty, axis=1)).mean(axis=1))
    return f"{ratio:.2f}", f"{step:.3f}"


def _rest_step(sensor) -> float:
    """The sensor model's own tick-to-tick change sd of Ty at rest (white and smooth parts, 25 Hz)."""
    i = AXES.index("ty")
    rho = float(smooth_autocorrelation(np.array([TICK_S]), sensor.smooth_tau_s[i])[0])
    return math.sqrt(2 * sensor.white_sd[i] ** 2 + 2 * sensor.smooth_sd[i] ** 2 * (1 - rho))


LITERATURE = {
    "min_jerk": "minimum-jerk reaching (Flash & Hogan, 1985)",
    "stiffness": "arm endpoint stiffness of a few hundred N/m (Mussa-Ivaldi, Hogan & Bizzi, 1985)",
    "delay": "visual feedback delay of 100–200 ms (motor control literature)",
    "tremor": "physiological tremor at 8–12 Hz",
    "submovements": "intermittent corrections at 1–3 Hz (Miall, Weir & Stein, 1993; Doeringer & Hogan, 1998)",
}


def _left_out(ev: Evidence) -> dict | None:
    """The identification's ``left_out`` (the log's ticks in real test-split windows), None when it has none."""
    return ev.identification.get("left_out") if ev.identification is not None else None


def _log_source(ev: Evidence) -> str:
    """How the rows name the log as ``pipeline identify`` read it."""
    left = _left_out(ev)
    if ev.identification is None:
        return "the kuka2016 DataRecord log (pipeline identify)"
    if left is None:
        return "the kuka2016 DataRecord log (pipeline identify, every tick: the real test split's windows included)"
    return "the kuka2016 DataRecord log, its ticks in real test-split windows left out (pipeline identify)"


def calibration_rows(cfg: SimConfig, ev: Evidence) -> list[tuple[str, str, str, str, str]]:
    """(parameter, value in use, source, what the recordings give, agrees) in table order."""
    s, p, b, pr, v = cfg.sensor, cfg.person, cfg.board, cfg.protocol, cfg.servo
    log = _log_source(ev)
    rows: list[tuple[str, object, str, Callable[[Evidence], float] | None]] = []
    for i, axis in enumerate(AXES):
        rows.append((f"sensor.white_sd[{axis}]", s.white_sd[i], f"{log}: still stretches", _noise("white_sd", i)))
        rows.append((f"sensor.smooth_sd[{axis}]", s.smooth_sd[i], f"{log}: still stretches", _noise("smooth_sd", i)))
        rows.append((f"sensor.smooth_tau_s[{axis}]", s.smooth_tau_s[i], f"{log}: still stretches", _noise("smooth_tau_s", i)))
    for axis in RESIDUAL_AXES:
        i = AXES.index(axis)
        rows.append((f"sensor.residual[{axis}]", s.residual[i], f"{log}: median of the still stretches nobody held", _residual(i)))
    rows.append(
        (
            "sensor.drift_tau_s",
            s.drift_tau_s,
            f"{log}: still stretches (10 s rejected by the fit)",
            lambda ev: float(_model(ev)["drift_tau_s"]) if _model(ev) else math.nan,
        )
    )
    rough = f"{log}: 25 Hz roughness w[k] − (w[k−1] + w[k+1])/2, moving over still, g = 1 − exp(−|v|/v0)"
    for i, axis in enumerate(("fx", "fy")):
        rows.append(
            (
                f"sensor.vibration_sd[{axis}]",
                s.vibration_sd[i],
                f"{rough}: the excess over the AR(2)'s roughness gain",
                _vibration(cfg, "vibration_sd", i),
            )
        )
    rows.append(("sensor.vibration_speed_scale_m_s", s.vibration_speed_scale_m_s, f"{rough}: v0", _vibration(cfg, "speed_scale_m_s")))
    for source, axes in (("fx", ("fz", "ty")), ("fy", ("tx", "tz"))):
        for axis in axes:
            i = AXES.index(axis)
            rows.append(
                (
                    f"sensor.vibration_from_{source}[{axis}]",
                    getattr(s, f"vibration_from_{source}")[i],
                    f"{log}: slope of {axis}'s roughness on {source}'s, flange faster than 5 cm/s",
                    _vibration(cfg, f"from_{source}", i),
                )
            )
    rows.append(
        (
            "sensor.vibration_hz, vibration_bandwidth_hz",
            f"{s.vibration_hz:g} Hz, {s.vibration_bandwidth_hz:g} Hz",
            "the kuka2016 Results_SF.txt (fx, fy at 100 Hz, the same session): moving minus still spectrum, "
            "a hump 6–20 Hz, maximum near 11 Hz (see pipeline/sim/config.py)",
            None,
        )
    )
    rows.append(("servo.lag_s", v.lag_s, f"{log}: x/y motion against the forces", _servo_lag))
    rows.append(("board.grip_offset_m", b.grip_offset_m, f"{log}: Tx on Fy", _grip))
    rows.append(("board.length_m, mass_kg", f"{b.length_m:g} m, {b.mass_kg:g} kg", "thesis section 3.5 (571 mm, 2.0 kg)", None))
    rows.append(("person.weight_share", p.weight_share, f"{log}: still Fz with the hand on the board and let go", _weight_share(cfg)))
    rows.append(
        (
            "person.forearm_slope",
            p.forearm_slope,
            "kuka2016 training windows (train split): within-window ty on fx, less the grip offset, over the lever",
            _forearm(cfg),
        )
    )
    windows = "kuka2016 training windows (train split)"
    rows.append(
        (
            "person.rotation_inward_share",
            p.rotation_inward_share,
            f"{windows}: rotation windows' mean Fx on |mean Tz|, × the lever",
            _grasp(cfg, "rotation_inward_share"),
        )
    )
    rows.append(
        (
            "person.moving_pull_n",
            p.moving_pull_n,
            f"{windows}: mean Fx at |Tz| → 0, both intents, less sensor.residual[fx]",
            _grasp(cfg, "moving_pull_n"),
        )
    )
    lift = _lift_source(ev.real)
    for name in ("moving_lift_n", "translation_lift_n"):
        rows.append(
            (f"person.{name}", getattr(p, name), lift, lambda ev, name=name: float(ev.lift[name]) if ev.lift is not None else math.nan)
        )
    rows.append(
        (
            "person.lift_sway, lift_sway_tau_s",
            f"{_range(p.lift_sway)}, {p.lift_sway_tau_s:g} s",
            "the kuka2016 DataRecord log, fitted off-line once on the whole log, the real test split's windows "
            "included (in-sample; not pipeline identify): calibrated Ty's window rms while the flange translates "
            "(> 5 cm/s, |yaw rate| < 0.05 rad/s), 4–75 ticks, where it follows Fz (the hand's vertical force); an "
            "AR(1) sway fitted beside the simulation's other parts (see pipeline/sim/config.py)",
            None,
        )
    )
    rows.append(
        (
            "person.max_force_n",
            p.max_force_n,
            f"thesis section 4.5: |F| mu = {THESIS_FORCE[0]} N, sigma = {THESIS_FORCE[1]} N (mu + 2 sigma = "
            f"{THESIS_FORCE[0] + 2 * THESIS_FORCE[1]:.1f} N), at the person's own speed; an attempt asked to go "
            "faster (Table 21's fast rotation) scales it, and the stretch accepted before waiting, by its speed over "
            "Table 21's self-selected mean (the robot's damping: force in proportion to speed)",
            None,
        )
    )
    for name, (mean, sd), unit in (
        ("speed_rotation", pr.speed_rotation, "rad/s"),
        ("speed_translation", pr.speed_translation, "m/s"),
        ("speed_fast_rotation", pr.speed_fast_rotation, "rad/s"),
        ("speed_slow_translation", pr.speed_slow_translation, "m/s"),
    ):
        rows.append((f"protocol.{name}", f"{mean:g} ± {sd:g} {unit}", "thesis Table 21 (the intended speeds are drawn from it)", None))
    rows.append(("person.patience_s", p.patience_s, "thesis: every trial completed, in 6–12 s (chapter 4); well above", None))
    rows.append(("protocol.train_patience_s", pr.train_patience_s, "thesis section 3.3.2: data collected in each held mode", None))
    rows.append(("person.stiffness_n_m", p.stiffness_n_m, LITERATURE["stiffness"], None))
    rows.append(("person.delay_s", p.delay_s, LITERATURE["delay"], None))
    rows.append(("person.tremor_hz", p.tremor_hz, LITERATURE["tremor"], None))
    rows.append(("person.submovement_hz", p.submovement_hz, LITERATURE["submovements"], None))
    rows.append(("person.wrist_max_nm", p.wrist_max_nm, "thesis section 3.5: one hand, so no large torque", None))
    modulation, steps = window_modulation(ev.real)
    rows.append(
        (
            "person.submovement_depth",
            p.submovement_depth,
            f"chosen by hand against the {windows}: |Tz| varies within a window by {modulation} of its mean "
            "(median window sd / |mean|); the hand–robot loop passes it on (see pipeline/sim/config.py)",
            None,
        )
    )
    rows.append(
        (
            "person.tremor_base_n, tremor_gain",
            f"{_range(p.tremor_base_n)} N, {_range(p.tremor_gain)}",
            f"chosen by hand against the {windows}: median mean |tick-to-tick change| of Ty {steps} N·m; the "
            f"sensor alone gives a tick-to-tick change sd of {_rest_step(s):.3f} at rest (see pipeline/sim/config.py)",
            None,
        )
    )
    for name in (
        "damping_n_s_m",
        "tolerance_m",
        "stall_extra_m",
        "retry_after_s",
        "relax_s",
        "effort_rate_per_s",
        "effort_cap",
        "learning",
        "correction_sd_m",
        "along_board_share",
    ):
        rows.append((f"person.{name}", getattr(p, name), "modelling choice (see pipeline/sim/config.py)", None))
    outside = {
        f"person.{name}": bounds
        for name, bounds in (ev.lift or {}).get("proposed_ranges", {}).items()
        if name in (ev.lift or {}).get("outside", [])
    }
    out = []
    for name, value, source, fit in rows:
        fitted = fit(ev) if fit is not None else math.nan
        agrees = _inside(value, fitted) if fit is not None else ""
        if name in outside:  # the fit proposed a range no lift can have: said, not used
            agrees = f"no: the fitted range {outside[name][0]:.3g}–{outside[name][1]:.3g} N leaves the valid one (≥ 0 N)"
        out.append((name, _range(value), source, f"{fitted:.4g}" if math.isfinite(fitted) else "", agrees))
    return out


def _left_out_note(ev: Evidence) -> str:
    left = _left_out(ev)
    if ev.identification is None:
        return "No identification of the log was given."
    if left is None:
        return "The log was identified on every tick: its stretches cut into windows of the real test split are included (in-sample)."
    found = left["windows_found"]
    return (
        f"{found.get('test', 0)} of the real test split's {left['windows_searched'].get('test', 0)} windows were cut "
        f"from the DataRecord log (found in it tick by tick; {found.get('train', 0)} of the train split's "
        f"{left['windows_searched'].get('train', 0)} too): the values from pipeline identify are identified "
        f"without those {left['ticks_left_out']} ticks ({left['moving_ticks_left_out']} of the "
        f"{left['moving_ticks']} where the flange moves), the log cut there. The lift sway alone was fitted on "
        "the whole log."
    )


def calibration_table(cfg: SimConfig, ev: Evidence) -> Table:
    notes = (
        "Value in use: the simulation's configuration (ranges are the intervals subjects are drawn from). "
        "From the recordings: what the real 2016 data give for it, recomputed on this run; agrees: the value "
        "lies in the range in use (or within 25 % of a single value).",
        "The kuka2016 windows serve only through their train split; closed-loop and selection tables are results, "
        "never a source. The sensor's Fz noise is taken from the stretches where nobody held the board.",
        _left_out_note(ev),
    )
    return Table(
        None,
        "sim_calibration",
        "Where the simulated person's and sensor's values come from",
        ("Parameter", "Value in use", "Source", "From the recordings", "Agrees"),
        tuple(calibration_rows(cfg, ev)),
        notes,
        align="lllrc",
    )


def _identification_values(document: dict) -> list[float]:
    """Every number the rows read from ``pipeline identify``'s JSON (raises on a file of another shape)."""
    found = document["identification"]
    values = [float(found["grip"]["offset_m"]), float(found["servo_xy"]["lag_s"])]
    model = found["rest"].get("model")
    if model is not None:
        values.append(float(model["drift_tau_s"]))
        values += [float(v) for key in ("white_sd", "smooth_sd", "smooth_tau_s") for v in model[key]]
    left = document.get("left_out")
    if left is not None:  # what the identification left out of the log (pipeline.studies.identify_log.left_out_summary)
        values += [int(left[key]) for key in ("ticks_left_out", "moving_ticks_left_out", "moving_ticks")]
        values += [int(v) for key in ("windows_found", "windows_searched") for v in dict(left[key]).values()]
    return values


def _read_lift_fit(path: str | Path) -> dict:
    """pipeline fit-lift's JSON, checked: the two fitted centres as finite numbers."""
    try:
        document = json.loads(Path(path).read_text())
        values = [float(document[name]) for name in ("moving_lift_n", "translation_lift_n")]
        for name in document.get("outside", []):
            values += [float(v) for v in document["proposed_ranges"][name]]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise PipelineError(path, "moving_lift_n, translation_lift_n", f"expected pipeline fit-lift's JSON ({exc!r})") from None
    if not all(math.isfinite(v) for v in values):
        raise PipelineError(path, "moving_lift_n, translation_lift_n", f"expected finite numbers, got {values}")
    return document


def run(
    sim_cfg: SimConfig,
    identification: str | Path | None,
    real_sequences: str | Path | None,
    table_stem: str | Path,
    lift_fit: str | Path | None = None,
) -> Table:
    """Read the evidence that exists, write ``<table_stem>.{md,tex,csv}``."""
    document = None
    if identification is not None:
        try:
            document = json.loads(Path(identification).read_text())
            _identification_values(document)
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise PipelineError(identification, "identification", f"expected pipeline identify's JSON ({exc!r})") from None
    real = read_sequences(real_sequences) if real_sequences is not None else None
    lift = _read_lift_fit(lift_fit) if lift_fit is not None else None
    table = calibration_table(sim_cfg, Evidence(document, real, lift))
    write_table(table, Path(table_stem))
    return table


def disagreeing(table: Table) -> list[str]:
    """The parameters whose value in use the recordings contradict (the table's Agrees column "no")."""
    agrees = table.header.index("Agrees")
    return [row[0] for row in table.rows if row[agrees] == "no"]
