"""The tables and the figure of the simulation check (:mod:`pipeline.studies.validate`).

From its JSON-ready document: ``table_sim_validation`` (every check, out of sample and in-sample,
per state count, with the sampling and reference notes), ``table_sim_validation_verdict`` (the
out-of-sample checks against their targets, a sentence first) and ``table_sim_validation_statistics``
(per-window statistics, simulated beside real); from the windows themselves,
``figure_sim_validation`` (their spread).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from pipeline.core.trial import LABELLED_INTENTS
from pipeline.core.tables import Table
from pipeline.studies.validate_windows import SIM_CONDITIONS, TARGETS, Windows, lag1_autocorrelation

UNITS = {"fx": "N", "fy": "N", "fz": "N", "tx": "N·m", "ty": "N·m", "tz": "N·m"}


def format_counts(counts: Mapping[str, int]) -> str:
    """Counts by intent as "rotation / translation"."""
    return " / ".join(str(counts[i]) for i in LABELLED_INTENTS)


def verdict_table(document: Mapping) -> Table:
    """The verdict (:func:`~pipeline.studies.validate.verdict`) as a small table: one row per out-of-sample check."""
    found = document["verdict"]
    body = []
    for c in found["checks"]:
        sign = "≥" if c["at_least"] else "≤"
        if "per_state_count" in c:
            values = c["per_state_count"]
            value = f"median {c['value']:.1f} % ({min(values):.1f}–{max(values):.1f} over {len(values)} state counts)"
            result = (
                f"{'passes' if c['passes'] else 'fails'}: {c['state_counts_passing']} of {len(values)} state "
                f"counts {sign} {c['target']:.0f}"
            )
        else:
            value = f"{c['value']:.1f} %"
            result = "passes" if c["passes"] else "fails"
        body.append((c["check"], c["windows"], value, f"{sign} {c['target']:.0f} %", result))
    pooled = document["out_of_sample"]["two_sample"]["pooled"]["mean_sd_range"]
    notes = (
        found["sentence"],
        f"Out of sample: every check uses the real windows of the test split ({document['real_test_split']}), which "
        "no calibration, selection or tuning of the simulated person and sensor reads (those read the real train "
        "split; the robot's identification leaves the log's ticks in test-split windows out); the simulated windows "
        "are the rotation- and translation-mode training campaigns (HMMs trained on their train split, tested on "
        "their test split). Targets: the project's acceptance levels for the simulation (sim→real ≥ "
        f"{TARGETS['sim_to_real']:.0f} %, real→sim ≥ {TARGETS['real_to_sim']:.0f} %, two-sample classifier ≤ "
        f"{TARGETS['two_sample']:.0f} %).",
        "Rule: a check over the numbers of HMM states passes when the median over the state counts meets its target; "
        "the verdict says how many state counts do. The two-sample classifier is checked one intent at a time; "
        f"pooled over both intents it is {100 * pooled:.1f} %, not a check, since errors of opposite sign in the "
        "two intents cancel there. Every row in full, and the in-sample rows: table_sim_validation.",
    )
    return Table(
        None,
        "sim_validation_verdict",
        "Does the simulation pass for real? The out-of-sample checks",
        ("Check", "Windows", "This run", "Target", "Verdict"),
        tuple(body),
        notes,
        align="lllll",
    )


def _spread(values: Sequence[float]) -> str:
    """median (min–max) in %."""
    v = 100 * np.asarray(values, dtype=float)
    return f"{np.median(v):.1f} ({v.min():.1f}–{v.max():.1f})"


def _pct(value: float) -> str:
    return f"{100 * value:.1f}"


def wilson_half_width(accuracy: float, n: int, confidence: float = 0.95) -> float:
    """Half the width of the Wilson interval of an accuracy over ``n`` independent windows (in points of %)."""
    from scipy.stats import binomtest

    interval = binomtest(round(accuracy * n), n).proportion_ci(confidence_level=confidence, method="wilson")
    return 50.0 * (interval.high - interval.low)


def _sampling_note(document: dict) -> str:
    """How far a row's accuracy may move by the draw of its test windows alone."""
    parts = []
    oos, reference = document["out_of_sample"], document["reference"]
    for rows, name in ((oos["sim_to_real"], "sim→real"), (oos["real_to_sim"], "real→sim"), (reference["real_to_real"], "real→real")):
        n = sum(rows[0]["n_test"].values())
        accuracy = float(np.median([r["accuracy"] for r in rows]))
        parts.append(f"{name} ±{wilson_half_width(accuracy, n):.1f} points ({n} windows at {100 * accuracy:.1f} %)")
    for intent in LABELLED_INTENTS:
        n = 2 * min(document["windows"]["real_test"][intent], document["windows"]["sim_train"][intent])
        accuracy = oos["two_sample"][intent]["mean_sd_range"]
        parts.append(f"two-sample, {intent} ±{wilson_half_width(accuracy, n):.1f} points ({n} windows at {100 * accuracy:.1f} %)")
    return (
        "Sampling: a 95 % Wilson interval about each target row's median, windows taken as independent, spans "
        + "; ".join(parts)
        + ". Windows of one trial (or one overlap group of the real files) are correlated, "
        "so the true intervals are wider; a difference smaller than these is not a finding. How much the "
        "simulated person's draw moves the rows: the cross-subject rows below, and other seeds."
    )


IN_SAMPLE = "in-sample (calibration windows)"


def _reference_note(document: dict) -> str:
    """Whether real→sim's HMMs, trained on the real test split's fewer windows, are weaker models of real windows:
    their median on the real train split against the train split's HMMs' median on the test split, within the
    latter's sampling interval (:func:`wilson_half_width`) or below it."""

    def median(rows: Sequence[Mapping]) -> float:
        return float(np.median([100 * r["accuracy"] for r in rows]))

    reference, oos = document["reference"], document["out_of_sample"]
    train = document["in_sample"]["train_split"]
    reverse, forward = median(reference["real_test_to_real_train"]), median(reference["real_to_real"])
    n = sum(reference["real_to_real"][0]["n_test"].values())
    weaker = reverse < forward - wilson_half_width(forward / 100, n)
    verdict = (
        "weaker models of real windows, so part of the real→sim row's shortfall may be theirs"
        if weaker
        else "no weaker models of real windows (within the sampling interval)"
    )
    return (
        f"real→sim's HMMs are trained on the real test split ({format_counts(document['windows']['real_test'])} windows; "
        f"the train split has {format_counts(document['windows']['real_train'])}): on the real train split they score "
        f"{reverse:.1f} % (median over state counts), the train split's HMMs {forward:.1f} % on the test split, so "
        f"they are {verdict}. On the simulated test windows they score {median(oos['real_to_sim']):.1f} %, the "
        f"train split's HMMs {median(train['real_to_sim']):.1f} % (in-sample)."
    )


def _two_sample_cells(two: Mapping, parts: Sequence[str] = ("pooled", *LABELLED_INTENTS)) -> str:
    """ "a / b; c / d; …": mean, sd, range / plus steps, for each part."""
    return "; ".join(f"{_pct(two[k]['mean_sd_range'])} / {_pct(two[k]['mean_sd_range_steps'])}" for k in parts)


def validation_table(document: dict) -> Table:
    oos, reference, in_sample = document["out_of_sample"], document["reference"], document["in_sample"]
    states = [row["n_states"] for row in oos["sim_to_real"]]
    header = ("Check", *[f"{n} states" for n in states], "Target")
    blank = [""] * (len(states) - 1)
    counts = {k: " / ".join(str(v[i]) for i in LABELLED_INTENTS) for k, v in document["windows"].items()}
    real_test = f"the real test split ({counts['real_test']})"

    def accuracy(rows: Sequence[Mapping], key: str = "accuracy") -> list[str]:
        return [_pct(r[key]) for r in rows]

    body = [
        (
            f"sim→real: trained on simulated, tested on {real_test}, out of sample (%)",
            *accuracy(oos["sim_to_real"]),
            f"≥ {TARGETS['sim_to_real']:.0f}",
        ),
        ("  balanced accuracy (%)", *accuracy(oos["sim_to_real"], "balanced_accuracy"), ""),
        ("  recall of translation (%)", *[_pct(r["recall"]["translation"]) for r in oos["sim_to_real"]], ""),
        (
            f"real→sim: trained on {real_test}, tested on the simulated test windows, out of sample (%)",
            *accuracy(oos["real_to_sim"]),
            f"≥ {TARGETS['real_to_sim']:.0f}",
        ),
        ("  balanced accuracy (%)", *accuracy(oos["real_to_sim"], "balanced_accuracy"), ""),
    ]
    for mode in SIM_CONDITIONS:
        for intent in LABELLED_INTENTS:
            key = f"{intent}@{mode}"
            by_mode = oos.get("real_to_sim_by_mode") or []
            if by_mode and all(key in r["recall"] for r in by_mode):
                moving = "the board follows" if intent == mode else "the board held"
                body.append(
                    (
                        f"  recall, {intent} intent in {mode} mode ({moving}; the real test split's HMMs, every simulated test window, %)",
                        *[_pct(r["recall"][key]) for r in by_mode],
                        "",
                    )
                )
    cut = document.get("as_cut")
    if cut:
        body += [
            (
                f"  simulated windows cut as the real ones (|mean Tz| ≥ {cut['threshold']:.2f} N·m): real→sim, the real "
                "test split's HMMs (%)",
                *accuracy(oos["as_cut"]["real_to_sim"]),
                "",
            ),
            (
                "  the same cut: sim→real, trained on the cut simulated windows, tested on the real test split (%)",
                *accuracy(oos["as_cut"]["sim_to_real"]),
                "",
            ),
        ]
    body += [
        (
            "real→real: trained on the real train split, tested on the real test split (reference, %)",
            *accuracy(reference["real_to_real"]),
            "",
        ),
        (
            "  the reverse: trained on the real test split (real→sim's HMMs), tested on the real train split (%)",
            *accuracy(reference["real_test_to_real_train"]),
            "",
        ),
    ]
    two = oos["two_sample"]
    for intent in LABELLED_INTENTS:
        body.append(
            (
                f"Two-sample classifier, {intent} windows, the real test split ({document['windows']['real_test'][intent]} "
                "windows): mean, sd, range (%, 50 = indistinguishable)",
                _pct(two[intent]["mean_sd_range"]),
                *blank,
                f"≤ {TARGETS['two_sample']:.0f}",
            )
        )
    body += [
        (
            "  both intents pooled (errors of opposite sign in the two intents cancel: not a check, %)",
            _pct(two["pooled"]["mean_sd_range"]),
            *blank,
            "",
        ),
        (
            "  plus mean |tick-to-tick change|: rotation; translation; pooled (%)",
            "; ".join(_pct(two[k]["mean_sd_range_steps"]) for k in (*LABELLED_INTENTS, "pooled")),
            *blank,
            "",
        ),
    ]
    train = in_sample["train_split"]
    every = in_sample.get("every_window")
    if every:
        body += [
            (f"sim→real, tested on every real window ({counts['real_all']}), {IN_SAMPLE} (%)", *accuracy(every["sim_to_real"]), ""),
            (f"  real→sim, trained on every real window, {IN_SAMPLE} (%)", *accuracy(every["real_to_sim"]), ""),
            (
                f"  two-sample, every real window, pooled; rotation; translation: mean, sd, range / plus steps, {IN_SAMPLE} (%)",
                _two_sample_cells(every["two_sample"]),
                *blank,
                "",
            ),
        ]
    body += [
        (f"sim→real, tested on the real train split ({counts['real_train']}), {IN_SAMPLE} (%)", *accuracy(train["sim_to_real"]), ""),
        (f"  real→sim, trained on the real train split, {IN_SAMPLE} (%)", *accuracy(train["real_to_sim"]), ""),
    ]
    if "as_cut" in train:
        body += [
            (f"  real→sim, simulated windows cut as the real ones, {IN_SAMPLE} (%)", *accuracy(train["as_cut"]["real_to_sim"]), ""),
            (f"  sim→real, trained on the cut simulated windows, {IN_SAMPLE} (%)", *accuracy(train["as_cut"]["sim_to_real"]), ""),
        ]
    body.append(
        (
            f"  two-sample, the real train split, pooled; rotation; translation: mean, sd, range / plus steps, {IN_SAMPLE} (%)",
            _two_sample_cells(train["two_sample"]),
            *blank,
            "",
        )
    )
    subjects = document.get("subjects") or {}
    if subjects:
        people = list(subjects.values())
        out = [p["out_of_sample"] for p in people]
        ins = [p["in_sample"]["train_split"] for p in people]
        k_states = range(len(states))
        body += [
            (
                f"Across the cross-subject campaign's {len(people)} simulated people, median (min–max), the real test split: sim→real (%)",
                *[_spread([q["sim_to_real"][k] for q in out]) for k in k_states],
                "",
            ),
            ("  real→sim, trained on the real test split (%)", *[_spread([q["real_to_sim"][k] for q in out]) for k in k_states], ""),
        ]
        if all("real_to_sim_as_cut" in q for q in out):
            body.append(
                (
                    "  real→sim, the person's test windows cut as the real ones (%)",
                    *[_spread([q["real_to_sim_as_cut"][k] for q in out]) for k in k_states],
                    "",
                )
            )
        body += [
            (
                f"  two-sample, {part} windows: mean, sd, range / plus steps (%)"
                if part != "pooled"
                else "  two-sample, both intents pooled: mean, sd, range / plus steps (%)",
                f"{_spread([q['two_sample'][part]['mean_sd_range'] for q in out])} / "
                f"{_spread([q['two_sample'][part]['mean_sd_range_steps'] for q in out])}",
                *blank,
                "",
            )
            for part in (*LABELLED_INTENTS, "pooled")
        ]
        body += [
            (f"  the real train split, {IN_SAMPLE}: sim→real (%)", *[_spread([q["sim_to_real"][k] for q in ins]) for k in k_states], ""),
            (f"  the real train split, {IN_SAMPLE}: real→sim (%)", *[_spread([q["real_to_sim"][k] for q in ins]) for k in k_states], ""),
        ]
        if all("real_to_sim_as_cut" in q for q in ins):
            body.append(
                (
                    f"  the real train split, {IN_SAMPLE}: real→sim, test windows cut as the real ones (%)",
                    *[_spread([q["real_to_sim_as_cut"][k] for q in ins]) for k in k_states],
                    "",
                )
            )
        body += [
            (
                f"  the real train split, {IN_SAMPLE}: two-sample, {part}: mean, sd, range / plus steps (%)",
                f"{_spread([q['two_sample'][part]['mean_sd_range'] for q in ins])} / "
                f"{_spread([q['two_sample'][part]['mean_sd_range_steps'] for q in ins])}",
                *blank,
                "",
            )
            for part in ("pooled", *LABELLED_INTENTS)
        ]
    every_note = f"; every real window: {counts['real_all']}" if "real_all" in counts else ""
    notes = (
        f"Windows of L = {document['window']} ticks, features {', '.join(document['features'])} (contract frame); "
        f"counts are rotation / translation windows. Simulated: rotation- and translation-mode training campaigns, "
        f"train split {counts['sim_train']}, test split {counts['sim_test']}. Real: the kuka2016 Jahmm files, "
        f"train split {counts['real_train']}, test split {counts['real_test']} ({document['real_test_split']})"
        f"{every_note}.",
        "Out of sample: the rows on the real test split, which no calibration, selection or tuning of the simulated "
        "person and sensor reads; the target rows are these. In-sample (calibration windows): the rows on the real "
        "train split, from which the person's forearm slope, grasp, lifts and the cut's threshold were calibrated "
        "(table_sim_calibration), and on every real window (two thirds of them the train split's); they say how well "
        "the calibration fits, not whether the simulation passes for real. The verdict: table_sim_validation_verdict.",
        "HMM pairs trained as the grid cells are (same training configuration); a window is rotation when "
        "LL(rotation) > LL(translation). The two-sample classifier is a standardised logistic regression, "
        "5-fold stratified cross-validation, simulated windows subsampled (seeded) to the number of real ones; "
        "one intent at a time (the target's rows) and pooled over both intents, where errors of opposite sign in "
        "the two intents cancel. Targets: the project's acceptance levels for the simulation. Nothing here is fed "
        "back into the simulator by the pipeline.",
        _reference_note(document),
        _sampling_note(document),
    )
    if cut:
        kept = " and ".join(
            f"{part} {' / '.join(str(cut['windows'][key][i]) for i in LABELLED_INTENTS)}"
            for part, key in (("train", "sim_train"), ("test", "sim_test"))
        )
        notes += (
            f"Cut as the real ones: the real files hold no window whose |mean Tz| is below their weakest train "
            f"window's, {cut['threshold']:.2f} N·m (the thesis extracted them from the movements and does not say how), while the simulated "
            "windows cover whole labelled runs, their starts and ends included. These rows leave out the simulated "
            f"windows weaker than that (cut before the modes are balanced; kept: {kept}), so they compare like "
            "with like; the target rows stay the ones on every simulated window.",
        )
    if subjects:
        ids = ", ".join(subjects)
        per_person = int(np.median([np.mean(list(p["windows"]["train"].values())) for p in subjects.values()]))
        default = int(np.mean(list(document["windows"]["sim_train"].values())))
        notes += (
            f"Cross-subject rows: about {per_person} training windows per intent and person (the default study's "
            f"person: {default}), so their HMMs are noisier for that reason too. "
            f"Each person ({ids}; s01 is the default study's, with fewer trials there) is "
            "drawn from sim.person's ranges by the seed and the id; their rotation- and translation-mode "
            "training windows (train split, modes balanced) against the real test split (and, in-sample, the "
            "real train split), and the real windows' HMMs on their test split. One person's row is one draw: "
            "these say how far the person model's realism depends on it.",
        )
    return Table(
        None,
        "sim_validation",
        "Is the simulation real enough? Simulated windows against the real kuka2016 windows",
        header,
        tuple(body),
        notes,
    )


def statistics_table(document: dict) -> Table:
    header = (
        "Statistic (median over windows)",
        "Feature",
        "Intent",
        "Simulated",
        "Real",
        "Simulated vs real",
        "Simulated, q25–q75",
        "Real, q25–q75",
    )
    names = {"mean": "window mean", "abs_mean": "window |mean|", "sd": "window sd", "lag1": "lag-1 autocorrelation"}
    body = []
    for stat, per_feature in document["statistics"].items():
        for feature, per_intent in per_feature.items():
            for intent, pair in per_intent.items():
                sim, real = pair["sim"]["median"], pair["real"]["median"]
                # Means can sit near zero, so they are compared by difference; spreads by ratio.
                if stat == "mean":
                    versus = f"{sim - real:+.3f}"
                else:
                    versus = f"×{sim / real:.2f}" if real != 0 else "–"
                spread = [f"{pair[source]['q25']:.3f} – {pair[source]['q75']:.3f}" for source in ("sim", "real")]
                body.append((names.get(stat, stat), feature, intent, f"{sim:.3f}", f"{real:.3f}", versus, *spread))
    notes = (
        "Units: N·m for ty, tz; N for fx; the autocorrelation is dimensionless. Last columns: simulated − real for "
        "means, simulated / real for the others; the quartiles over windows. The window mean of a feature that "
        "flips sign with the movement's direction (tz) has one hump per direction, so its median says little: "
        "the |mean| rows compare its level, and their quartiles how much it varies from window to window. "
        "Simulated: train split of the rotation- and translation-mode campaigns; real: the kuka2016 windows of "
        "the train split (calibration windows: a diagnostic for changing the simulator, so it reads no test "
        "window). Figure: figure_sim_validation.",
    )
    return Table(None, "sim_validation_statistics", "Window statistics, simulated beside real", header, tuple(body), notes)


def validation_figure(sim: Windows, real: Windows, features: Sequence[str]):
    """4 × F panels (window mean, |mean|, sd, lag-1 autocorrelation per feature): boxes sim vs real per intent."""
    from matplotlib.figure import Figure

    stats = (
        ("window mean", lambda w: w.mean(axis=1)),
        ("window |mean|", lambda w: np.abs(w.mean(axis=1))),
        ("window sd", lambda w: w.std(axis=1)),
        ("lag-1 autocorrelation", lag1_autocorrelation),
    )
    fig = Figure(figsize=(3.4 * len(features) + 0.6, 10.6), layout="constrained")
    axes = fig.subplots(len(stats), len(features), squeeze=False)
    colours = {"sim": "#1F77B4", "real": "#D62728"}
    for r, (name, fn) in enumerate(stats):
        for c, feature in enumerate(features):
            ax = axes[r][c]
            data, positions, face = [], [], []
            for i, intent in enumerate(LABELLED_INTENTS):
                for j, source in enumerate(("sim", "real")):
                    values = fn((sim if source == "sim" else real).by_intent[intent])[:, c]
                    data.append(values[np.isfinite(values)])
                    positions.append(3 * i + j)
                    face.append(colours[source])
            boxes = ax.boxplot(data, positions=positions, widths=0.8, patch_artist=True, showfliers=False)
            for patch, colour in zip(boxes["boxes"], face):
                patch.set_facecolor(colour)
                patch.set_alpha(0.55)
            ax.set_xticks([0.5, 3.5], list(LABELLED_INTENTS))
            unit = "" if name.startswith("lag") else f" ({UNITS.get(feature, '')})"
            ax.set_title(f"{feature}: {name}{unit}", fontsize=9)
            ax.grid(axis="y", alpha=0.3)
    from matplotlib.patches import Patch

    fig.legend(
        [Patch(facecolor=colours[s], alpha=0.55) for s in ("sim", "real")],
        ["simulated", "real (kuka2016)"],
        loc="outside upper center",
        ncols=2,
        fontsize=9,
    )
    return fig
