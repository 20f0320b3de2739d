"""What this run finds: every claim the thesis' chapters 4–5 test, held against this run, with a verdict.

One row per comparison a claim rests on (a claim such as "2HMMs_OnlyImp is the least accurate"
rests on one comparison per other method). Each row names the claim, the thesis line it is made
on, the data (simulated closed loop, simulated fixed-mode replay, or the real kuka2016 files),
what the thesis says, what this run measured, the test and its Holm-corrected p, and a verdict
by the rule of :func:`verdict`:

- a claim of a direction (A more accurate than B; fewer switches; lower than): ``reproduced``
  when this run's difference has the claimed sign and, where the thesis says the difference is
  significant, Holm p < α; ``reversed`` when it has the other sign with Holm p < α; otherwise
  ``not significant``;
- a claim of no significant difference between two methods: ``reproduced`` when the test finds
  none (Holm p ≥ α), ``differs`` when it does;
- a published value (Table 19's 0 switches, Table 8's accuracy): ``differs`` when the test finds
  a difference (Holm p < α); ``reproduced`` when it finds none and this run's value is near the
  published one (:data:`pipeline.core.thesis.NEAR_RULE`); ``inconclusive`` when it finds none but the
  value is not near: too few trials or windows to tell;
- ``not testable`` when the test has no p-value (e.g. no completed trial of a method).

The comparisons between methods take their p-values from the evaluation's own test files
(``closed_loop_tests.parquet``, ``fixed_tests.parquet``: Welch's t-test on the completed trials,
Holm-corrected within each metric's family), so a reader can check every verdict there. The
tests this module runs itself (against a published value; fast/slow against self-selected speed;
Table 8 per state count) are Holm-corrected within their own family, named in the row.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.evaluation.stats import OVERALL, completed_only, holm, welch
from pipeline.core.tables import Table, table_stem, write_table
from pipeline.core.catalog import HMM_METHODS  # the thesis' HMM methods (Table 3)
from pipeline.core.thesis import NEAR_RULE, near_tolerance

REPRODUCED, NOT_SIGNIFICANT, INCONCLUSIVE, REVERSED, DIFFERS, NOT_TESTABLE = (
    "reproduced",
    "not significant",
    "inconclusive",
    "reversed",
    "differs",
    "not testable",
)
VERDICTS = (REPRODUCED, NOT_SIGNIFICANT, INCONCLUSIVE, REVERSED, DIFFERS, NOT_TESTABLE)
SWITCHFUNC = "SwitchFunc"
THESIS_TRIALS = 10  # trials per method and task in the thesis' Tables 5–18
FAST_SLOW = {"ROTATION": "fast rotation", "TRANSLATION": "slow translation"}
FINDINGS_TABLES = ("table_findings_claims", "table_findings")  # what run_findings writes (the workflow's outputs)


def verdict(
    expected: int, significance_claimed: bool, effect: float, p_holm: float, alpha: float = 0.05, tolerance: float | None = None
) -> str:
    """The verdict on one comparison (module docstring).

    Parameters
    ----------
    expected : {-1, 0, +1}
        The sign the thesis claims for the effect (this run's A − B, or this run − published);
        0: no difference.
    significance_claimed : bool
        Whether the thesis says the difference is significant (ignored when ``expected`` is 0).
    effect : float
        This run's difference.
    p_holm : float
        The comparison's Holm-corrected p-value (NaN: untestable).
    tolerance : float, optional
        For a published value (``expected`` 0): the largest |effect| that is near it; None for a
        claim of no significant difference between methods.
    """
    if expected not in (-1, 0, 1):
        raise ValueError(f"expected must be -1, 0 or +1 (got {expected!r})")
    if p_holm is None or not math.isfinite(p_holm) or effect is None or not math.isfinite(effect):
        return NOT_TESTABLE
    significant = p_holm < alpha
    if expected == 0:
        if significant:
            return DIFFERS
        return REPRODUCED if tolerance is None or abs(effect) <= tolerance + 1e-12 else INCONCLUSIVE
    sign = int(np.sign(effect))
    if sign == expected and (significant or not significance_claimed):
        return REPRODUCED
    if sign == -expected and significant:
        return REVERSED
    return NOT_SIGNIFICANT


@dataclass(frozen=True)
class Finding:
    """One row of the findings table: a comparison one claim of the thesis rests on."""

    claim: str
    line: int
    data: str
    comparison: str
    metric: str
    thesis_says: str
    this_run: str
    test: str
    p_holm: float
    verdict: str
    topic: str  # which likely cause applies when the verdict is not reproduced (with_causes' keys)
    brief: str  # the comparison in a few words, for the claim's sentence
    cause: str = ""


@dataclass(frozen=True)
class PairClaim:
    """A claim about two methods: the sign of A − B in ``metric`` (``expected``), significant or not."""

    claim: str
    line: int
    metric: str  # accuracy | n_switches
    method_a: str
    method_b: str
    expected: int
    significance_claimed: bool
    topic: str
    task: str = OVERALL  # a task of the tests file, or Overall
    source: str = "closed"  # closed (closed_loop_tests) | fixed (fixed_tests)


def _claims_between_methods() -> tuple[PairClaim, ...]:
    """The thesis' claims between methods (chapter 4 and its discussion, chapter 5)."""
    least = "2HMMs_OnlyImp is the least accurate (p < 0.05)"
    # line 917 gives p < 0.05 for OnlyImp's accuracy only; the fewer switches that follow carry none
    fewer = "2HMMs_RotTra and 4HMMs switch less than 2HMMs_OnlyImp"
    same = "2HMMs_RotTra and 4HMMs do not differ significantly in accuracy"
    best = "SwitchFunc is the most accurate at self-selected speeds (p < 0.05)"
    fewest = "SwitchFunc switches least at self-selected speeds (p < 0.05)"
    fast = "The HMM methods beat SwitchFunc in fast rotation and slow translation (p < 0.05)"
    return (
        *(
            PairClaim(least, 917, "accuracy", "2HMMs_OnlyImp", other, -1, True, "switchfunc" if other == SWITCHFUNC else "onlyimp")
            for other in ("2HMMs_RotTra", "4HMMs", SWITCHFUNC)
        ),
        *(PairClaim(fewer, 917, "n_switches", method, "2HMMs_OnlyImp", -1, False, "onlyimp") for method in ("2HMMs_RotTra", "4HMMs")),
        PairClaim(same, 919, "accuracy", "2HMMs_RotTra", "4HMMs", 0, False, "none"),
        *(PairClaim(best, 919, "accuracy", SWITCHFUNC, other, +1, True, "switchfunc") for other in HMM_METHODS),
        *(PairClaim(fewest, 919, "n_switches", SWITCHFUNC, other, -1, True, "switchfunc") for other in HMM_METHODS),
        *(
            PairClaim(fast, 921, "accuracy", method, SWITCHFUNC, +1, True, "none", task, "fixed")
            for task in FAST_SLOW
            for method in HMM_METHODS
        ),
    )


def _metric_text(metric: str, task: str, source: str) -> str:
    where = {"closed": "closed loop", "fixed": "fixed-mode replay"}[source]
    name = "accuracy" if metric == "accuracy" else "mode switches"
    group = FAST_SLOW.get(task, task) if source == "fixed" else task
    return f"{name}, {group} ({where}, completed trials)"


def _value(metric: str, value: float) -> str:
    return f"{100 * value:.1f} %" if metric == "accuracy" else f"{value:.2f}"


def _effect(metric: str, effect: float) -> str:
    return f"{100 * effect:+.1f} points" if metric == "accuracy" else f"{effect:+.2f}"


def _expected_text(expected: int, significant: bool, metric: str) -> str:
    if expected == 0:
        return "no significant difference"
    word = {("accuracy", 1): "higher", ("accuracy", -1): "lower", ("n_switches", 1): "more", ("n_switches", -1): "fewer"}
    return f"A {word[(metric, expected)]}" + (", p < 0.05" if significant else "")


def _p_text(p: float) -> str:
    return "–" if p is None or not math.isfinite(p) else f"{p:.3g}"


def pair_findings(claims: Sequence[PairClaim], tests: Mapping[str, pl.DataFrame], alpha: float = 0.05) -> list[Finding]:
    """Each claim between two methods against its row of the evaluation's tests (``tests``: source → tests file).

    The row is looked up in either order of the pair (the file holds each pair once); its means,
    Holm-corrected Welch p and family size are reported as they are in the file.
    """
    out = []
    for c in claims:
        frame = tests.get(c.source)
        if frame is None:
            continue
        rows = frame.filter(
            (pl.col("metric") == c.metric)
            & (pl.col("task") == c.task)
            & (
                ((pl.col("method_a") == c.method_a) & (pl.col("method_b") == c.method_b))
                | ((pl.col("method_a") == c.method_b) & (pl.col("method_b") == c.method_a))
            )
        )
        if rows.height == 0:
            continue
        r = rows.row(0, named=True)
        flip = r["method_a"] != c.method_a
        mean_a, mean_b = (r["mean_b"], r["mean_a"]) if flip else (r["mean_a"], r["mean_b"])
        n_a, n_b = (r["n_b"], r["n_a"]) if flip else (r["n_a"], r["n_b"])
        effect = float(mean_a - mean_b) if mean_a is not None and mean_b is not None else float("nan")
        this_run = (
            f"{_value(c.metric, mean_a)} vs {_value(c.metric, mean_b)} (n = {n_a}, {n_b}): {_effect(c.metric, effect)}"
            if math.isfinite(effect)
            else f"n = {n_a}, {n_b}: no mean to compare"
        )
        file = "closed_loop_tests" if c.source == "closed" else "fixed_tests"
        brief = (
            f"{c.method_a} {_value(c.metric, mean_a)} vs {c.method_b} {_value(c.metric, mean_b)}"
            if math.isfinite(effect)
            else f"{c.method_a} vs {c.method_b}: no mean to compare"
        )
        out.append(
            Finding(
                claim=c.claim,
                line=c.line,
                data="simulated",
                comparison=f"A = {c.method_a}, B = {c.method_b}",
                metric=_metric_text(c.metric, c.task, c.source),
                thesis_says=_expected_text(c.expected, c.significance_claimed, c.metric),
                this_run=this_run,
                test=f"Welch, Holm over the {r['family_size']} {c.metric} tests of {file}",
                p_holm=float(r["p_holm"]) if r["p_holm"] is not None else float("nan"),
                verdict=verdict(
                    c.expected, c.significance_claimed, effect, r["p_holm"] if r["p_holm"] is not None else float("nan"), alpha
                ),
                topic=c.topic,
                brief=brief,
            )
        )
    return out


def _welch_from_stats(values: np.ndarray, mean: float, sd: float, n: int) -> float:
    """Two-sided p of Welch's t-test of ``values`` against a published mean ± sd of n trials."""
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    if len(values) < 2:
        return float("nan")
    if np.ptp(values) == 0 and sd == 0:  # no spread on either side: the values are the published one, or not
        return 1.0 if values[0] == mean else 0.0
    from scipy import stats

    result = stats.ttest_ind_from_stats(values.mean(), values.std(ddof=1), len(values), mean, sd, n, equal_var=False)
    return float(result.pvalue)


def switchfunc_switch_findings(closed: pl.DataFrame, alpha: float = 0.05) -> list[Finding]:
    """Table 19's SwitchFunc: 0 switches in ROTATION and 2 in TRANSLATION (line 830, values of line 838),
    against this run's completed trials (Welch's t-test from the published mean ± sd of 10 trials)."""
    published = {
        "ROTATION": (0.0, 0.0, "0 switches (Table 19: 0.00 ± 0.00)"),
        "TRANSLATION": (2.0, 0.0, "2 switches (Table 19: 2.00 ± 0.00)"),
    }
    done = completed_only(closed).filter(pl.col("method") == SWITCHFUNC)
    rows, ps = [], []
    for task, (mean, sd, says) in published.items():
        values = done.filter(pl.col("task") == task)["n_switches"].to_numpy().astype(float)
        ps.append(_welch_from_stats(values, mean, sd, THESIS_TRIALS))
        rows.append((task, values, mean, says))
    adjusted = holm(ps)
    out = []
    for (task, values, mean, says), p in zip(rows, adjusted):
        effect = float(values.mean() - mean) if len(values) else float("nan")
        this_run = (
            f"{values.mean():.2f} ± {values.std(ddof=1):.2f} (n = {len(values)}): {effect:+.2f}"
            if len(values) > 1
            else f"n = {len(values)} completed trials"
        )
        out.append(
            Finding(
                claim=f"SwitchFunc switches {int(mean)} times in {task}",
                line=830,
                data="simulated",
                comparison=SWITCHFUNC,
                metric=f"mode switches, {task} (closed loop, completed trials)",
                thesis_says=says,
                this_run=this_run,
                test="Welch against the published mean ± sd of 10 trials, Holm over these 2",
                p_holm=float(p),
                verdict=verdict(0, False, effect, float(p), alpha, near_tolerance(mean, "switches")),
                topic="switchfunc",
                brief=f"{values.mean():.2f} switches against the thesis' {mean:.2f}" if len(values) else "no completed trial",
            )
        )
    return out


def fast_slow_findings(closed: pl.DataFrame, fixed: pl.DataFrame, alpha: float = 0.05) -> list[Finding]:
    """Line 921: the HMM methods' accuracy is lower in fast rotation and slow translation than at
    self-selected speed (fixed-mode replay against the closed loop; Welch, Holm over the 6 tests)."""
    closed, fixed = completed_only(closed), completed_only(fixed)
    rows, ps = [], []
    for task, label in FAST_SLOW.items():
        for method in HMM_METHODS:
            slow = fixed.filter((pl.col("method") == method) & (pl.col("task") == task))["accuracy"].to_numpy()
            own = closed.filter((pl.col("method") == method) & (pl.col("task") == task))["accuracy"].to_numpy()
            if not (len(slow) or len(own)):
                continue
            ps.append(welch(slow, own)[1])
            rows.append((task, label, method, slow, own))
    adjusted = holm(ps)
    out = []
    for (task, label, method, special, own), p in zip(rows, adjusted):
        effect = float(np.mean(special) - np.mean(own)) if len(special) and len(own) else float("nan")
        this_run = (
            f"{100 * np.mean(special):.1f} vs {100 * np.mean(own):.1f} % (n = {len(special)}, {len(own)}): {100 * effect:+.1f} points"
            if math.isfinite(effect)
            else "no completed trials to compare"
        )
        out.append(
            Finding(
                claim="The HMM methods are less accurate in fast rotation and slow translation than at self-selected speed",
                line=921,
                data="simulated",
                comparison=f"{method}: A = {label}, B = self-selected {task}",
                metric="accuracy (A fixed-mode replay, B closed loop; completed trials)",
                thesis_says="A lower",
                this_run=this_run,
                test=f"Welch, Holm over these {len(rows)}",
                p_holm=float(p),
                verdict=verdict(-1, False, effect, float(p), alpha),
                topic="fast_slow",
                brief=f"{method} {label} {100 * np.mean(special):.1f} % vs self-selected {100 * np.mean(own):.1f} %"
                if math.isfinite(effect)
                else f"{method}: no completed trials",
            )
        )
    return out


def real_table8_findings(cells: Sequence[Mapping], name: str, alpha: float = 0.05) -> list[Finding]:
    """Table 8 (lines 741–747: 93.3–95.8 % for 2–7 states, L = 25) on the real windows' held-out split:
    per state count a two-sided binomial test of this run's correct windows against the thesis' accuracy."""
    from scipy import stats

    from pipeline.core.thesis import values_of

    published = {int(v.row): v.value / 100 for v in values_of(8)}
    cells = sorted((c for c in cells if c["n_states"] in published and str(c["column"]) == "25"), key=lambda c: c["n_states"])
    ps = [float(stats.binomtest(c["n_correct"], c["n_test"], published[c["n_states"]]).pvalue) for c in cells]
    out = []
    for cell, p in zip(cells, holm(ps)):
        thesis = published[cell["n_states"]]
        acc = cell["n_correct"] / cell["n_test"]
        out.append(
            Finding(
                claim="2HMMs_RotTra reaches 93.3–95.8 % on held-out real windows (Table 8)",
                line=741,
                data=f"real ({name} files; this run's held-out split)",
                comparison=f"{cell['n_states']} states, L = 25",
                metric="window accuracy, held-out real windows",
                thesis_says=f"{100 * thesis:.1f} %",
                this_run=f"{100 * acc:.1f} % ({cell['n_correct']}/{cell['n_test']}): {100 * (acc - thesis):+.1f} points",
                test=f"binomial against the thesis' accuracy, Holm over these {len(cells)}",
                p_holm=float(p),
                verdict=verdict(0, False, acc - thesis, float(p), alpha, near_tolerance(100 * thesis, "%") / 100),
                topic="table8",
                brief=f"{cell['n_states']} states {100 * acc:.1f} % against the thesis' {100 * thesis:.1f} %",
            )
        )
    return out


AGREEMENT_LEVEL = 0.95  # a replay that agrees with the recorded decisions on at least this share of ticks reproduces them


def real_switchfunc_finding(agreement: float, n_ticks: int, name: str) -> Finding:
    """Line 807's parameters (f0 = 6.47 N, δ = 5.33 N): the real log replayed through SwitchFunc with
    them against the switching function's decisions recorded online in the same log."""
    ok = math.isfinite(agreement)
    return Finding(
        claim="The online switching function used f0 = 6.47 N and δ = 5.33 N",
        line=807,
        data=f"real ({name} DataRecord log, replayed)",
        comparison="SwitchFunc replayed vs its recorded online decisions",
        metric="share of ticks with the same decision",
        thesis_says=f"the same decisions (≥ {100 * AGREEMENT_LEVEL:.0f} % of ticks)",
        this_run=f"{100 * agreement:.1f} % of {n_ticks} ticks" if ok else "no recorded decisions",
        test=f"agreement ≥ {100 * AGREEMENT_LEVEL:.0f} % (no p-value)",
        p_holm=float("nan"),
        verdict=(REPRODUCED if agreement >= AGREEMENT_LEVEL else DIFFERS) if ok else NOT_TESTABLE,
        topic="none",
        brief=f"{100 * agreement:.1f} % of ticks agree" if ok else "no recorded decisions",
    )


# --- likely causes: what this run shows beside a disagreement ------------------------------------


def switchfunc_cause(closed: pl.DataFrame, params=None) -> str:
    """Why SwitchFunc fares worse here than in the thesis, in this run's own numbers (``params``: its SwitchFuncParams)."""
    from pipeline.core.trial import force_ceilings

    sf = closed.filter(pl.col("method") == SWITCHFUNC)
    evidence = []
    for task in ("ROTATION", "TRANSLATION", "COMBINED"):
        t = sf.filter(pl.col("task") == task)
        counts = [
            f"{t.filter(pl.col('ended') == ended).height} {label}"
            for ended, label in (("timed_out", "timed out"), ("abandoned", "abandoned"))
            if "ended" in t.columns and t.filter(pl.col("ended") == ended).height
        ]
        if counts:
            evidence.append(f"of its {t.height} {task} trials {' and '.join(counts)}")
    if params is not None:
        rotation = sf.filter(pl.col("task") == "ROTATION")
        if "force_ceiling" in rotation.columns and rotation.height:
            up = params.f0 + params.delta
            ceilings = [force_ceilings(v).get("rotation") for v in rotation["force_ceiling"].to_list()]
            above = sum(c is None or c > up for c in ceilings)
            evidence.append(
                f"in {above} of its {rotation.height} ROTATION trials the push the person learned to keep under "
                f"stayed above the switch to translation (f0 + δ = {up:.2f} N)"
            )
        evidence.append(f"its |F| (μ {params.mu:.2f} N, σ {params.sigma:.2f} N) is larger and wider than the thesis' (9.13 N, 5.33 N)")
    return (
        "The thesis' person practised first and learned how SwitchFunc switches (lines 666, 921); the simulated person "
        "starts fresh every trial and learns only within it" + (". Here " + "; ".join(evidence) if evidence else "") + "."
    )


ONLYIMP_CAUSE = (
    "Not tested here. The thesis' cause (line 917): the robot behaves differently once it switches than in the "
    "impedance mode the training data came from; the simulated hand reacts to the board alike in every mode, "
    "which may leave impedance-mode windows more like the switched ones than the real ones were."
)
TABLE8_CAUSE = (
    "Other windows: the thesis' held-out files are not published; this run's 80 held-out windows are a seeded "
    "2:1 split of the training files, correlated within groups of overlapping windows."
)
FAST_SLOW_CAUSE = (
    "The fast and slow trials are replays with the robot held in the matching mode, so the board follows the "
    "intent; the thesis' cause (line 921) is training at self-selected speed."
)
NO_CAUSE = "None shown by this run."
CAUSE_SEPARATOR = "\n"  # between a claim's causes in one cell (the Markdown table shows a space)


def with_causes(findings: Sequence[Finding], closed: pl.DataFrame, switchfunc=None) -> list[Finding]:
    """Each finding that is not reproduced gets the likely cause this run shows (or says it shows none)."""
    causes = {
        "switchfunc": switchfunc_cause(closed, switchfunc),
        "onlyimp": ONLYIMP_CAUSE,
        "table8": TABLE8_CAUSE,
        "fast_slow": FAST_SLOW_CAUSE,
        "none": NO_CAUSE,
    }
    return [replace(f, cause="" if f.verdict == REPRODUCED else causes[f.topic]) for f in findings]


def verdict_rule_note(alpha: float) -> str:
    return (
        f"Verdict: a claimed direction is reproduced when this run's difference has its sign and, where the thesis "
        f"says it is significant, Holm p < {alpha:g}; reversed when it has the other sign with Holm p < {alpha:g}; "
        "otherwise not significant. A claimed absence of a significant difference is reproduced when the test finds "
        f"none (Holm p ≥ {alpha:g}) and differs when it finds one. A published value differs when the test finds a "
        f"difference, is reproduced when it finds none and this run's value is {NEAR_RULE}, and is inconclusive "
        "when it finds none but the value is not that near (too few trials or windows to tell). Not testable: no "
        "p-value."
    )


def findings_table(findings: Sequence[Finding], alpha: float) -> Table:
    """One row per comparison: the claim, its line, the data, what the thesis says, this run, the test, Holm p, verdict."""
    header = ("Claim", "Thesis line", "Data", "Comparison", "Metric", "Thesis says", "This run", "Test", "p (Holm)", "Verdict")
    body = tuple(
        (f.claim, str(f.line), f.data, f.comparison, f.metric, f.thesis_says, f.this_run, f.test, _p_text(f.p_holm), f.verdict)
        for f in findings
    )
    counts = {v: sum(f.verdict == v for f in findings) for v in VERDICTS}
    summary = f"{len(findings)} comparisons: " + ", ".join(f"{n} {v}" for v, n in counts.items() if n) + "."
    notes = (
        summary,
        verdict_rule_note(alpha),
        "Claims from the thesis' chapters 4 and 5, one row per comparison a claim rests on; 'Thesis line' is the line "
        "of reference/nguyen2016-thesis.txt that makes it. Between methods, A − B is tested with the evaluation's own "
        "tests (reports/tables/table_welch_tests*, processed/sim/eval/*_tests.parquet: Welch's t-test on the "
        "completed trials, Holm-corrected per metric); the thesis' methods only (2HMMs_CV is beyond the thesis).",
    )
    return Table(None, "findings", "What this run finds: the thesis' claims held against this run", header, body, notes)


def claim_verdict(verdicts: Sequence[str]) -> str:
    """A claim's verdict from its comparisons': reproduced only when all are; else the strongest disagreement
    (reversed, then differs, then not significant, then inconclusive); not testable when none could be tested."""
    tested = [v for v in verdicts if v != NOT_TESTABLE]
    if not tested:
        return NOT_TESTABLE
    for v in (REVERSED, DIFFERS, NOT_SIGNIFICANT, INCONCLUSIVE):
        if v in tested:
            return v
    return REPRODUCED


@dataclass(frozen=True)
class ClaimSummary:
    claim: str
    line: int
    data: str
    verdict: str
    this_run: str  # "3 of 3 reversed: SwitchFunc 58.7 % vs 2HMMs_OnlyImp 90.9 % (Holm p = 2e-07); ..."
    cause: str  # the likely causes this run shows, CAUSE_SEPARATOR between them ("" when reproduced)


def summarize_claims(findings: Sequence[Finding]) -> list[ClaimSummary]:
    """One summary per claim, in the order the claims first appear."""
    out = []
    for claim in dict.fromkeys(f.claim for f in findings):
        rows = [f for f in findings if f.claim == claim]
        overall = claim_verdict([f.verdict for f in rows])
        tally = ", ".join(f"{n} of {len(rows)} {v}" for v, n in ((v, sum(f.verdict == v for f in rows)) for v in VERDICTS) if n)
        shown = rows if overall == REPRODUCED else [f for f in rows if f.verdict != REPRODUCED]
        details = "; ".join(
            f"{f.brief}"
            + (f" ({f.verdict})" if len(set(f.verdict for f in shown)) > 1 else "")
            + (f", Holm p = {_p_text(f.p_holm)}" if math.isfinite(f.p_holm) else "")
            for f in shown
        )
        causes = CAUSE_SEPARATOR.join(dict.fromkeys(f.cause for f in shown if f.cause))
        out.append(ClaimSummary(claim, rows[0].line, rows[0].data, overall, f"{tally}: {details}", causes))
    return out


def claims_table(findings: Sequence[Finding], alpha: float) -> Table:
    """One row per claim: its verdict over its comparisons, what this run measured, and the likely cause of a disagreement."""
    summaries = summarize_claims(findings)
    header = ("Claim", "Thesis line", "Data", "Verdict", "This run", "Likely cause")
    body = tuple((c.claim, str(c.line), c.data, c.verdict, c.this_run, c.cause) for c in summaries)
    agree = sum(c.verdict == REPRODUCED for c in summaries)
    notes = (
        f"{agree} of {len(summaries)} claims reproduced. A claim is reproduced only when every comparison it rests on "
        "is (table_findings: one row per comparison); otherwise its verdict is the strongest disagreement among them "
        "(reversed, then differs, then not significant, then inconclusive).",
        verdict_rule_note(alpha),
    )
    return Table(None, "findings_claims", "What this run finds, claim by claim", header, body, notes)


def run_findings(
    out_dir: str | Path,
    closed_metrics: str | Path,
    closed_tests: str | Path,
    fixed_metrics: str | Path,
    fixed_tests: str | Path,
    switchfunc: str | Path | None = None,
    real_cells: Sequence[str | Path] = (),
    real_predictions: str | Path | None = None,
    real_name: str = "kuka2016",
) -> list[Path]:
    """Read the evaluation's files (and the real dataset's Table 8 cells and replay, when given), write ``table_findings``."""
    from pipeline.recognize.factory import read_switchfunc
    from pipeline.core.fileio import read_parquet
    from pipeline.models.grid import read_cell

    closed = read_parquet(closed_metrics)[0]
    fixed = read_parquet(fixed_metrics)[0]
    closed_t, meta = read_parquet(closed_tests)
    fixed_t = read_parquet(fixed_tests)[0]
    alpha = float(meta.get("alpha", 0.05))
    findings = pair_findings(_claims_between_methods(), {"closed": closed_t, "fixed": fixed_t}, alpha)
    findings += switchfunc_switch_findings(closed, alpha)
    findings += fast_slow_findings(closed, fixed, alpha)
    if real_cells:
        findings += real_table8_findings([read_cell(p) for p in real_cells], real_name, alpha)
    if real_predictions is not None:
        from pipeline.recognize.replay import agreement

        replayed = agreement(read_parquet(real_predictions)[0]).filter(pl.col("method") == SWITCHFUNC)
        if replayed.height:
            findings.append(real_switchfunc_finding(float(replayed["agreement"][0]), int(replayed["n_recorded"][0]), real_name))
    findings = with_causes(findings, closed, read_switchfunc(switchfunc) if switchfunc else None)
    written: list[Path] = []
    for table in (claims_table(findings, alpha), findings_table(findings, alpha)):
        written += write_table(table, table_stem(Path(out_dir), None, table.slug, None))
    return written
