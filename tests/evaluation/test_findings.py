"""The findings table: the verdict rule, hand-built test families for every verdict, and rows a reader
can check against the evaluation's own tests file."""

from __future__ import annotations

import csv
import math
import re

import numpy as np
import polars as pl
import pytest

from conftest import ROOT
from pipeline.evaluation import findings as fd
from pipeline.core.fileio import write_parquet
from pipeline.evaluation.stats import pairwise_tests

METHODS = ("2HMMs_OnlyImp", "2HMMs_RotTra", "4HMMs", "SwitchFunc")


def test_the_verdict_rule():
    v = fd.verdict
    assert v(-1, True, -0.1, 0.001) == fd.REPRODUCED
    assert v(-1, True, -0.1, 0.2) == fd.NOT_SIGNIFICANT  # right sign, the thesis says significant, it is not
    assert v(-1, False, -0.1, 0.2) == fd.REPRODUCED  # right sign, no significance claimed
    assert v(-1, True, +0.1, 0.001) == fd.REVERSED
    assert v(-1, False, +0.1, 0.001) == fd.REVERSED
    assert v(-1, True, +0.1, 0.2) == fd.NOT_SIGNIFICANT  # the other sign, but not significantly
    assert v(+1, True, 0.0, 0.9) == fd.NOT_SIGNIFICANT
    assert v(0, False, 0.3, 0.2) == fd.REPRODUCED and v(0, False, 0.3, 0.01) == fd.DIFFERS
    # a published value: no difference found is not enough, the value must be near it too
    assert v(0, False, 0.05, 0.2, tolerance=0.1) == fd.REPRODUCED
    assert v(0, False, 6.0, 0.2, tolerance=0.1) == fd.INCONCLUSIVE
    assert v(0, False, 6.0, 0.01, tolerance=0.1) == fd.DIFFERS
    assert v(+1, True, 0.1, float("nan")) == fd.NOT_TESTABLE
    with pytest.raises(ValueError):
        v(2, True, 0.1, 0.01)


def _metrics(rng, means: dict[str, float], sd: float = 0.02, n: int = 10, task: str = "ROTATION") -> pl.DataFrame:
    rows = []
    for method, mean in means.items():
        for k, value in enumerate(rng.normal(mean, sd, n)):
            rows.append(
                {
                    "method": method,
                    "task": task,
                    "trial_id": f"t{k:02d}",
                    "accuracy": float(value),
                    "n_switches": int(k % 3),
                    "ended": "completed",
                }
            )
    return pl.DataFrame(rows)


LEAST = [c for c in fd._claims_between_methods() if c.line == 917]  # OnlyImp least accurate: three comparisons


@pytest.mark.parametrize(
    "means, expected",
    [
        ({"2HMMs_OnlyImp": 0.70, "2HMMs_RotTra": 0.90, "4HMMs": 0.90, "SwitchFunc": 0.95}, fd.REPRODUCED),
        ({"2HMMs_OnlyImp": 0.95, "2HMMs_RotTra": 0.70, "4HMMs": 0.70, "SwitchFunc": 0.70}, fd.REVERSED),
        ({"2HMMs_OnlyImp": 0.90, "2HMMs_RotTra": 0.90, "4HMMs": 0.90, "SwitchFunc": 0.90}, fd.NOT_SIGNIFICANT),
    ],
)
def test_a_hand_built_family_gives_each_verdict(rng, means, expected):
    tests = pairwise_tests(_metrics(rng, means), "accuracy", METHODS)
    found = fd.pair_findings(LEAST, {"closed": tests})
    assert len(found) == 3
    if expected == fd.NOT_SIGNIFICANT:  # equal means: the noise decides the sign, never the significance
        assert all(f.verdict in (fd.NOT_SIGNIFICANT, fd.REPRODUCED) for f in found)
        assert all(f.p_holm >= 0.05 for f in found) and any(f.verdict == fd.NOT_SIGNIFICANT for f in found)
    else:
        assert {f.verdict for f in found} == {expected}
    # each row's p is the tests file's Holm-corrected Welch p of that pair, whichever order the file holds it in
    for f in found:
        b = f.comparison.split("B = ")[1]
        row = tests.filter((pl.col("task") == "Overall") & (pl.col("method_a") == "2HMMs_OnlyImp") & (pl.col("method_b") == b))
        assert f.p_holm == row["p_holm"][0]
    assert fd.claim_verdict([f.verdict for f in found]) == (fd.NOT_SIGNIFICANT if expected == fd.NOT_SIGNIFICANT else expected)


def test_a_claim_is_reproduced_only_when_every_comparison_is():
    assert fd.claim_verdict([fd.REPRODUCED, fd.REPRODUCED]) == fd.REPRODUCED
    assert fd.claim_verdict([fd.REPRODUCED, fd.NOT_SIGNIFICANT]) == fd.NOT_SIGNIFICANT
    assert fd.claim_verdict([fd.NOT_SIGNIFICANT, fd.REVERSED, fd.DIFFERS]) == fd.REVERSED
    assert fd.claim_verdict([fd.NOT_TESTABLE, fd.REPRODUCED]) == fd.REPRODUCED
    assert fd.claim_verdict([fd.NOT_TESTABLE]) == fd.NOT_TESTABLE


def test_published_switch_counts_and_time_capped_trials():
    # SwitchFunc ROTATION: the thesis' 0 ± 0 switches; here 0 in every completed trial, and a timed-out trial
    # with 30 that must not count.
    rows = [
        {"method": "SwitchFunc", "task": "ROTATION", "trial_id": f"r{k}", "n_switches": n, "accuracy": 0.9, "ended": ended}
        for k, (n, ended) in enumerate([(0, "completed"), (0, "completed"), (0, "completed"), (0, "completed"), (30, "timed_out")])
    ]
    rows += [
        {"method": "SwitchFunc", "task": "TRANSLATION", "trial_id": f"t{k}", "n_switches": n, "accuracy": 0.8, "ended": "completed"}
        for k, n in enumerate([4, 5, 4, 6, 5, 4])
    ]
    found = {f.metric.split(", ")[1].split(" ")[0]: f for f in fd.switchfunc_switch_findings(pl.DataFrame(rows))}
    assert found["ROTATION"].verdict == fd.REPRODUCED and "(n = 4)" in found["ROTATION"].this_run
    assert found["TRANSLATION"].verdict == fd.DIFFERS and found["TRANSLATION"].p_holm < 0.05
    # 0, 0, 9, 0, 15: not significantly more than 0 with five trials, but nowhere near it
    rows[2]["n_switches"], rows[3]["n_switches"], rows[4]["ended"] = 9, 15, "completed"
    rows[4]["n_switches"] = 0
    rotation = fd.switchfunc_switch_findings(pl.DataFrame(rows))[0]
    assert rotation.p_holm >= 0.05 and rotation.verdict == fd.INCONCLUSIVE


def test_table_8_on_real_windows_is_a_binomial_test_per_state_count():
    cells = [
        {"n_states": 2, "column": "25", "n_correct": 75, "n_test": 80},  # 93.8 %: the thesis' 93.3 %
        {"n_states": 5, "column": "25", "n_correct": 60, "n_test": 80},  # 75 %: far below 95.8 %
        {"n_states": 4, "column": "25", "n_correct": 70, "n_test": 80},  # 87.5 %: 5.8 points below, not significantly
        {"n_states": 3, "column": "20", "n_correct": 10, "n_test": 80},
    ]  # another window length: not Table 8
    found = fd.real_table8_findings(cells, "kuka2016")
    assert [f.comparison for f in found] == ["2 states, L = 25", "4 states, L = 25", "5 states, L = 25"]
    assert [f.verdict for f in found] == [fd.REPRODUCED, fd.INCONCLUSIVE, fd.DIFFERS]
    assert found[0].data.startswith("real") and "Holm over these 3" in found[0].test


def test_fast_and_slow_against_self_selected(rng):
    closed = _metrics(rng, {m: 0.95 for m in fd.HMM_METHODS}, task="ROTATION")
    fixed = _metrics(rng, {m: 0.80 for m in fd.HMM_METHODS}, task="ROTATION")
    found = fd.fast_slow_findings(closed, fixed)
    assert len(found) == 3 and {f.verdict for f in found} == {fd.REPRODUCED}
    found = fd.fast_slow_findings(fixed, closed)  # faster here than at self-selected speed, significantly
    assert {f.verdict for f in found} == {fd.REVERSED}


def test_the_verb_writes_rows_checkable_against_the_tests_file(tmp_path, rng):
    closed = pl.concat(
        [
            _metrics(rng, {"2HMMs_OnlyImp": 0.9, "2HMMs_RotTra": 0.9, "4HMMs": 0.9, "SwitchFunc": 0.5}, task=t)
            for t in ("ROTATION", "TRANSLATION", "COMBINED")
        ]
    )
    fixed = pl.concat(
        [
            _metrics(rng, {"2HMMs_OnlyImp": 0.8, "2HMMs_RotTra": 0.8, "4HMMs": 0.8, "SwitchFunc": 0.1}, task=t)
            for t in ("ROTATION", "TRANSLATION")
        ]
    )
    paths = {}
    for name, frame in (("closed_metrics", closed), ("fixed_metrics", fixed)):
        paths[name] = tmp_path / f"{name}.parquet"
        write_parquet(frame, paths[name], {})
    for name, frame in (("closed_tests", closed), ("fixed_tests", fixed)):
        paths[name] = tmp_path / f"{name}.parquet"
        tests = pl.concat([pairwise_tests(frame, value, METHODS) for value in ("accuracy", "n_switches")])
        write_parquet(tests, paths[name], {"alpha": 0.05})
    written = fd.run_findings(
        tmp_path / "tables", paths["closed_metrics"], paths["closed_tests"], paths["fixed_metrics"], paths["fixed_tests"]
    )
    assert sorted(p.name for p in written) == sorted(f"{s}{e}" for s in fd.FINDINGS_TABLES for e in (".md", ".tex", ".csv"))
    rows = list(csv.DictReader((tmp_path / "tables" / "table_findings.csv").open(encoding="utf-8")))
    best = [r for r in rows if r["Claim"].startswith("SwitchFunc is the most accurate")]
    assert len(best) == 3 and {r["Verdict"] for r in best} == {fd.REVERSED}
    tests = pl.read_parquet(paths["closed_tests"])
    for r in best:
        other = r["Comparison"].split("B = ")[1]
        p = tests.filter(
            (pl.col("metric") == "accuracy")
            & (pl.col("task") == "Overall")
            & (pl.col("method_a") == other)
            & (pl.col("method_b") == "SwitchFunc")
        )["p_holm"][0]
        assert math.isclose(float(r["p (Holm)"]), p, rel_tol=1e-2)
    claims = list(csv.DictReader((tmp_path / "tables" / "table_findings_claims.csv").open(encoding="utf-8")))
    best = next(c for c in claims if c["Claim"].startswith("SwitchFunc is the most accurate"))
    assert best["Verdict"] == fd.REVERSED and best["Likely cause"].startswith("The thesis' person practised first")
    assert best["This run"].startswith("3 of 3 reversed: SwitchFunc ")
    assert next(c for c in claims if c["Claim"].startswith("The HMM methods are less accurate"))["Verdict"] == fd.REPRODUCED
    assert np.isfinite([float(r["p (Holm)"]) for r in rows if r["p (Holm)"] != "–"]).all()


THESIS_TEXT = ROOT.parent / "shared" / "reference" / "nguyen2016-thesis.txt"


@pytest.mark.skipif(not THESIS_TEXT.is_file(), reason=f"the thesis text is not at {THESIS_TEXT}")
def test_each_claim_between_methods_cites_a_line_that_makes_it():
    """The cited line speaks of the claim's metric; a claim held to p < 0.05 has it in that line or in the
    caption of a figure the line names (the thesis' Figures 33–35 mark p < 0.05 with stars)."""
    lines = THESIS_TEXT.read_text(encoding="utf-8").splitlines()
    captions = {m.group(1): line for line in lines if (m := re.match(r"Figure (\d+): ", line))}
    for claim in fd._claims_between_methods():
        text = lines[claim.line - 1]
        assert re.search("switch" if claim.metric == "n_switches" else "accura|perform", text, re.I), claim
        if claim.significance_claimed:
            figures = re.findall(r"Figure (\d+)", text)
            assert "p < 0.05" in text or any("p < 0.05" in captions.get(f, "") for f in figures), claim
