"""The simulated person against the published behaviour: Table 21's speeds as measured on the simulated
runs, and a table of those speeds, section 4.5's |F| and how the closed-loop trials ended beside the
thesis' values (its person completed every trial)."""

from __future__ import annotations

import polars as pl

from pipeline.core.catalog import METHOD_ORDER, TASKS
from pipeline.core.tables import Table
from pipeline.core.thesis import THESIS_FORCE, THESIS_SPEEDS
from pipeline.evaluation.stats import COMPLETED
from pipeline.report.table_text import STOPPED_SHORT, fixed as _f


def speeds_table(speeds: pl.DataFrame) -> Table:
    """Table 21: measured speeds, self-selected vs fast rotation / slow translation, with n.

    ``speeds`` (:func:`pipeline.evaluation.evaluate.measured_speeds`): one row per run with ``setting``
    (self_selected/fast/slow), ``task``, ``speed`` (rad/s or m/s) and ``ended``.
    """

    def cell(task, setting, scale):
        values = speeds.filter((pl.col("task") == task) & (pl.col("setting") == setting))["speed"].to_numpy() * scale
        if len(values) < 2:
            return ("x", "x", str(len(values)) if len(values) else "x")
        return (_f(values.mean()), _f(values.std(ddof=1)), str(len(values)))

    body = (
        ("Rotation (rad/s)", *cell("ROTATION", "self_selected", 1), *cell("ROTATION", "fast", 1), "x", "x", "x"),
        ("Translation (cm/s)", *cell("TRANSLATION", "self_selected", 100), "x", "x", "x", *cell("TRANSLATION", "slow", 100)),
    )
    header = (
        "Tasks",
        "Self-selected mean",
        "Self-selected deviation",
        "Self-selected n",
        "Fast rotation mean",
        "Fast rotation deviation",
        "Fast rotation n",
        "Slow translation mean",
        "Slow translation deviation",
        "Slow translation n",
    )

    def stopped_short(task, setting):
        sub = speeds.filter((pl.col("task") == task) & (pl.col("setting") == setting))
        return sub.filter(pl.col("ended") != COMPLETED).height if "ended" in sub.columns else 0

    counts = ", ".join(
        f"{task.lower()} {label}: {stopped_short(task, setting)}"
        for task, setting, label in (
            ("ROTATION", "self_selected", "self-selected"),
            ("TRANSLATION", "self_selected", "self-selected"),
            ("ROTATION", "fast", "fast"),
            ("TRANSLATION", "slow", "slow"),
        )
    )
    notes = (
        "Measured from the simulated trials, one speed per run: |Δyaw| or the grip's displacement between the run's "
        "first and last tick (intent onset to the last non-rest tick) / run time. n counts runs: self-selected = the "
        "closed-loop ROTATION and TRANSLATION trials run once by each method (a trial run by five methods is five runs); "
        "fast/slow = the fixed-mode trials (robot held in the matching mode), one run each.",
        f"Every run is included, those that stopped short too (abandoned or timed out — {counts}).",
    )
    return Table(21, "speeds", "Self-selected speeds and fast rotation/ slow translation speed", header, body, notes)


def behaviour_table(speeds: pl.DataFrame, closed: pl.DataFrame, force_mu_sigma: tuple[float, float] | None) -> Table:
    """The simulated person against the published behaviour: Table 21's speeds, |F|, how trials ended.

    ``speeds``: :func:`pipeline.evaluation.evaluate.measured_speeds`; ``closed``: the closed-loop trial metrics
    (``method``, ``task``, ``ended``); ``force_mu_sigma``: mu and sigma of |F| on the training
    campaigns (SwitchFunc's fit), or None.
    """
    rows = []
    labels = {
        ("ROTATION", "self_selected"): ("Self-selected rotation speed", "rad/s", 1.0),
        ("TRANSLATION", "self_selected"): ("Self-selected translation speed", "cm/s", 100.0),
        ("ROTATION", "fast"): ("Fast rotation speed", "rad/s", 1.0),
        ("TRANSLATION", "slow"): ("Slow translation speed", "cm/s", 100.0),
    }

    def speed_row(label: str, unit: str, scale: float, key: tuple[str, str], runs: pl.DataFrame) -> tuple[str, ...]:
        mean, sd = THESIS_SPEEDS[key]
        values = runs.filter((pl.col("task") == key[0]) & (pl.col("setting") == key[1]))["speed"].to_numpy() * scale
        simulated = f"{_f(values.mean())} ± {_f(values.std(ddof=1))} (n = {len(values)})" if len(values) > 1 else "x"
        ratio = f"{100 * (values.mean() / (mean * scale) - 1):+.0f} %" if len(values) > 1 else "x"
        return (f"{label} ({unit})", simulated, f"{_f(mean * scale)} ± {_f(sd * scale)}", ratio)

    for key, (label, unit, scale) in labels.items():
        rows.append(speed_row(label, unit, scale, key, speeds))
    # The self-selected speeds pool every method's closed-loop runs: each method's own, since a
    # recognizer that holds the robot in the other mode slows the board whatever the person does.
    for key in (("ROTATION", "self_selected"), ("TRANSLATION", "self_selected")):
        label, unit, scale = labels[key]
        for method in METHOD_ORDER if "recognizer" in speeds.columns else ():
            runs = speeds.filter(pl.col("recognizer") == method)
            if runs.height:
                rows.append(speed_row(f"{label}, {method}'s runs", unit, scale, key, runs))
    if force_mu_sigma is not None:
        for name, value, thesis in (("mu", force_mu_sigma[0], THESIS_FORCE[0]), ("sigma", force_mu_sigma[1], THESIS_FORCE[1])):
            rows.append((f"|F| {name}, training campaigns (N)", _f(value), _f(thesis), f"{100 * (value / thesis - 1):+.0f} %"))
    for method in METHOD_ORDER:
        sub = closed.filter(pl.col("method") == method)
        if sub.height == 0:
            continue
        parts = []
        for task in TASKS:
            t = sub.filter(pl.col("task") == task)
            if t.height:
                short = [
                    f"{t.filter(pl.col('ended') == ended).height} {label}"
                    for ended, label in STOPPED_SHORT.items()
                    if t.filter(pl.col("ended") == ended).height
                ]
                parts.append(
                    f"{task} {t.filter(pl.col('ended') == COMPLETED).height}/{t.height}" + (f" ({', '.join(short)})" if short else "")
                )
        done = sub.filter(pl.col("ended") == COMPLETED).height
        rows.append((f"Closed-loop trials completed, {method}", ", ".join(parts), "all", f"{100 * done / sub.height:.0f} %"))
    if "force_ceiling" in closed.columns:
        from pipeline.core.trial import force_ceilings  # not at import: the workflow's DAG imports this module

        # how often the person learned to keep a turn's push under one that had worked (pipeline.sim.person)
        for method in METHOD_ORDER:
            sub = closed.filter(pl.col("method") == method)
            if sub.height == 0:
                continue
            learned = sub.filter(pl.col("force_ceiling") != "")
            parts = [
                f"{task} {learned.filter(pl.col('task') == task).height}/{sub.filter(pl.col('task') == task).height}"
                for task in TASKS
                if sub.filter(pl.col("task") == task).height
            ]
            values = [n for v in learned["force_ceiling"].to_list() for n in force_ceilings(v).values()]
            spread = (
                "none"
                if not values
                else f"{_f(min(values))} N"
                if _f(min(values)) == _f(max(values))
                else f"{_f(min(values))}–{_f(max(values))} N"
            )
            rows.append(
                (
                    f"Closed-loop trials with a learned force ceiling, {method}",
                    f"{', '.join(parts)} ({spread})",
                    "x",
                    f"{100 * learned.height / sub.height:.0f} %",
                )
            )
    notes = (
        "Speeds as in Table 21 (every run, those that stopped short too); |F| over the labelled ticks of the campaigns "
        "SwitchFunc is fitted on; the thesis' values: Table 21 and section 4.5. The thesis' person completed every "
        "trial, in 6-12 s. Last column: simulated / thesis − 1, or the share of trials completed.",
        "The simulated person's speeds are drawn around Table 21 as intentions; these are the speeds the board "
        "actually made. Nothing here is fed back into the simulator.",
        "Learned force ceiling: after a turn's grip slid sideways under a push harder than any that had turned the "
        "board, the person keeps later turns of the trial under that push (the thesis' person learned to rotate "
        "gently under the switching function); in brackets the ceilings' range. The thesis reports no such count.",
    )
    return Table(
        None,
        "sim_behaviour",
        "The simulated person against the published behaviour",
        ("Quantity", "Simulated", "Thesis", "Simulated vs thesis"),
        tuple(rows),
        notes,
    )
