"""The robot identification's table: the real log beside its re-simulation, and the notes that say how.

``reports/tables/table_robot_identification.*``: per quantity (the robot's force–velocity relation and
servo fits under the log's own forces, the simulated person's sideways relation, the rest noise, the
grip offset) the value identified from the real kuka2016 log, the simulated one
(:class:`pipeline.studies.identify_resim.SimCheck`) and whether they agree within 25 %
(:data:`TOLERANCE`); the notes give the identified servo lags, the noise model, the sideways pushes, the
hand's share of the board's weight and what of the log was left out. :func:`comparison_rows` also gives
the JSON's ``comparison`` rows (:func:`pipeline.studies.identify.run`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pipeline.core.config import AXES
from pipeline.core.tables import Table
from pipeline.sim.config import BoardConfig, PersonConfig
from pipeline.sim.person import GRAVITY
from pipeline.studies.identify_results import Pushes, RestNoise, RobotIdentification

if TYPE_CHECKING:  # for annotations only: the re-simulation loads MuJoCo
    from pipeline.studies.identify_resim import SimCheck


TOLERANCE = 0.25


def comparison_rows(ident: RobotIdentification, check: SimCheck | None) -> list[tuple[str, str, float | None, float | None]]:
    """(quantity, unit, real, simulated) in table order."""
    sim = check
    r = ident.settings["robot"]
    ref = f"{ident.sideways.reference_rate:g} m/s"
    delayed = f"with the identified {sim.replay_dead_time_s:g} s dead time" if sim else "with the identified dead time"
    rows = [
        (
            f"robot, the log's forces: |Fy| at {ref} sideways",
            "N",
            ident.sideways.at_reference,
            sim.replay_sideways.at_reference if sim else None,
        ),
        (
            "robot, the log's forces: |Fy| per sideways speed (slope)",
            "N·s/m",
            ident.sideways.slope,
            sim.replay_sideways.slope if sim else None,
        ),
        (
            f"robot {delayed}, the log's forces: |Fy| at {ref} sideways",
            "N",
            ident.sideways.at_reference,
            sim.replay_dead_time_sideways.at_reference if sim else None,
        ),
        (
            f"robot {delayed}, the log's forces: |Fy| per sideways speed (slope)",
            "N·s/m",
            ident.sideways.slope,
            sim.replay_dead_time_sideways.slope if sim else None,
        ),
        (
            "robot, the log's forces: x/y speed per force beyond dead zone (fit: fraction/b)",
            "m/(N·s)",
            ident.servo_xy.fraction / r["b_y"],
            sim.replay_servo_xy.fraction / r["b_y"] if sim else None,
        ),
        (
            "robot, the log's forces: yaw rate per Tz (fit: fraction/c)",
            "rad/(N·m·s)",
            ident.servo_yaw.fraction / r["c_z"],
            sim.replay_servo_yaw.fraction / r["c_z"] if sim else None,
        ),
        (f"simulated person: |Fy| at {ref} sideways", "N", ident.sideways.at_reference, sim.sideways.at_reference if sim else None),
        ("simulated person: |Fy| per sideways speed (slope)", "N·s/m", ident.sideways.slope, sim.sideways.slope if sim else None),
    ]
    for i, axis in ((0, "Fx"), (1, "Fy"), (5, "Tz")):
        unit = "N" if axis.startswith("F") else "N·m"
        rows.append((f"rest sd {axis}", unit, ident.rest.total_sd[i], sim.rest.total_sd[i] if sim else None))
    for i, axis in ((0, "Fx"), (4, "Ty"), (5, "Tz")):
        unit = "N" if axis.startswith("F") else "N·m"
        rows.append((f"rest tick-to-tick change sd {axis}", unit, ident.rest.step_sd[i], sim.rest.step_sd[i] if sim else None))
    for i, axis in ((0, "Fx"), (4, "Ty"), (5, "Tz")):
        rows.append((f"rest lag-1 autocorrelation {axis} (25 Hz)", "", ident.rest.lag1[i], sim.rest.lag1[i] if sim else None))
    rows.append(("grip offset below the sensor (Tx on Fy)", "m", ident.grip.from_tx_m, sim.grip.from_tx_m if sim else None))
    rows.append(("grip offset below the sensor (−Ty on Fx)", "m", ident.grip.from_ty_m, sim.grip.from_ty_m if sim else None))
    return rows


def carried_share(held_fz_n: float, unheld_fz_n: float, mass_kg: float) -> float:
    """Share of the board's weight the hand carried at rest: the still Fz with the hand on the board
    against let go, over the board's weight (NaN when either was not seen)."""
    return abs(unheld_fz_n - held_fz_n) / (mass_kg * GRAVITY)


def _weight_note(rest: RestNoise) -> str:
    """The share of the board's weight the hand carried at rest (the person model's weight_share)."""
    if not (math.isfinite(rest.held_fz_n) and math.isfinite(rest.unheld_fz_n)):
        return "Hand's share of the board's weight: not identifiable (no still stretch with and without the hand)."
    mass = BoardConfig().mass_kg
    share = carried_share(rest.held_fz_n, rest.unheld_fz_n, mass)
    low, high = PersonConfig().weight_share
    return (
        f"Hand's share of the board's weight at rest: median still Fz {rest.held_fz_n:.2f} N with the hand on the "
        f"board, {rest.unheld_fz_n:.2f} N let go, so the hand carried {share * mass * GRAVITY:.2f} N of "
        f"{mass * GRAVITY:.2f} N ({share:.2f}); the person model draws weight_share from {low:g}-{high:g}."
    )


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _pushes_note(real: Pushes, simulated: Pushes | None, settings: dict) -> str:
    def describe(p: Pushes) -> str:
        if not p.n:
            return "none"
        return (
            f"{p.n}, median {_fmt(p.median_duration_s)} s long, peak {_fmt(p.median_peak_speed_m_s)} m/s "
            f"and {_fmt(p.median_peak_force_n)} N"
        )

    text = (
        f"Sideways pushes (|v_y| >= {settings['fit_min_speed_m_s']:g} m/s for >= {settings['min_push_s']:g} s): real log {describe(real)}"
    )
    if simulated is not None:
        text += f"; simulated person {describe(simulated)}"
    return text + "."


def _noise_note(rest: RestNoise) -> str:
    m = rest.model
    if m is None:
        return "Rest noise model: not fitted."
    parts = ", ".join(
        f"{a} {w:.3g}/{s:.3g}/{t:.2g} s/{d:.3g}" for a, w, s, t, d in zip(AXES, m.white_sd, m.smooth_sd, m.smooth_tau_s, m.drift_sd)
    )
    return (
        f"Rest noise model fitted to the still stretches (white sd / smooth sd / smooth τ / drift sd, drift τ "
        f"{m.drift_tau_s:g} s; Fz proposed from the unheld stretches): {parts}. Tick-to-tick change and lag-1 "
        "autocorrelation within still stretches (each stretch's mean removed)."
    )


def comparison_table(ident: RobotIdentification, check: SimCheck | None, log_sha256: str, left_out: dict | None = None):
    """Real vs simulated force–velocity relations and rest noise, with a "within 25 %" column; ``left_out``:
    :func:`pipeline.studies.identify_log.left_out_summary` (a note says what was left out)."""
    rows = []
    for name, unit, real, simulated in comparison_rows(ident, check):
        if real is None or simulated is None or not real:
            diff, ok = "n/a", "n/a"
        else:
            rel = (simulated - real) / abs(real)
            diff, ok = f"{100 * rel:+.0f} %", ("pass" if abs(rel) <= TOLERANCE else "fail")
        rows.append((name, unit, _fmt(real), _fmt(simulated), diff, ok))
    xy, yaw = ident.servo_xy, ident.servo_yaw
    notes = (
        f"Real: kuka2016 DataRecord log (sha256 {log_sha256[:16]}…); simulated: pipeline.sim as configured "
        "(the workflow's sim: section; its defaults are these identified values, except the yaw lag and the x/y dead time, see pipeline/sim/config.py).",
        _left_out_note(left_out),
        "\"robot, the log's forces\": the log's calibrated forces drive the simulated controller and servo "
        "(impedance mode, nobody at the board), estimated on the log's own ticks; the robot alone. "
        '"robot with the identified dead time": the same with the fitted latency added on x and y, which the '
        "simulator leaves out by default (it makes the simulated person's hand and the robot limit-cycle; "
        "see ServoConfig in pipeline/sim/config.py). "
        '"simulated person": a translation-mode trial of the simulated person (intended 0.10 and 0.15 m/s); '
        "robot and person together, so the person model's way of pushing enters.",
        f"Identified servo lag x/y {xy.lag_s:.3f} s (fraction {xy.fraction:.4f}, R² {xy.r2:.2f}, latency {xy.latency_s:.2f} s); "
        f"yaw {yaw.lag_s:.3f} s (fraction {yaw.fraction:.4f}, R² {yaw.r2:.2f}, latency {yaw.latency_s:.2f} s).",
        "Medians of |effort| per bin of |rate|, line through the bins weighted by tick counts; rest sd over still "
        f"stretches (>= {ident.settings['still_min_s']:g} s below {ident.settings['still_speed_m_s']:g} m/s); "
        "simulated rest: no person, the robot holding its pose, every tick (the log's still stretches stood although "
        "their Fx often passed the ±3 N dead zone)"
        + (f"; an admitting robot with the same sensor crept on {check.rest_moving_share:.0%} of its ticks." if check else "."),
        _pushes_note(ident.sideways_pushes, check.sideways_pushes if check else None, ident.settings),
        _noise_note(ident.rest),
        f"Grip offset: robust slope of Tx on Fy (|Fy| >= {ident.settings['offset_min_abs_force_n']:g} N, R² "
        f"{ident.grip.r2_tx:.2f}) and minus that of Ty on Fx (R² {ident.grip.r2_ty:.2f}; Ty also carries the hand's "
        "lift); simulated: an impedance-mode trial of the simulated person.",
        _weight_note(ident.rest),
        f"Diagnostic: the real forces through the fitted command structure give |Fy| at "
        f"{ident.sideways.reference_rate:g} m/s = {_fmt(ident.sideways_model_zero_latency.at_reference)} N without "
        f"latency and {_fmt(ident.sideways_model_fitted_latency.at_reference)} N with the fitted "
        f"{xy.latency_s:.2f} s.",
    )
    return Table(
        None,
        "robot_identification",
        "Robot identification: real log vs simulation",
        ("quantity", "unit", "real", "simulated", "difference", "within 25 %"),
        tuple(rows),
        notes,
        align="llrrrc",
    )


def _left_out_note(left_out: dict | None) -> str:
    if left_out is None:
        return "Every tick of the log is used (no labelled windows were given to leave out)."
    found = left_out["windows_found"]
    return (
        f"Left out: the {left_out['ticks_left_out']} ticks of the log ({left_out['moving_ticks_left_out']} of the "
        f"{left_out['moving_ticks']} where the flange moves faster than 3 cm/s) that carry the "
        f"{found.get('test', 0)} windows of the real test split found in it ({found.get('train', 0)} of the "
        f"train split's windows were found too, and kept); the log is cut there into {left_out['pieces']} pieces, "
        "each starting as after a gap."
    )
