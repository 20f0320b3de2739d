"""The result tables on hand-made metrics: how trials ended, completions, n, test families, latencies."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from pipeline.report import behaviour_tables as bt
from pipeline.report import eval_tables as et
from pipeline.evaluation.stats import completed_only, pairwise_tests

METHODS = ("2HMMs_OnlyImp", "2HMMs_RotTra", "4HMMs", "SwitchFunc")


def _metrics() -> pl.DataFrame:
    """Three COMBINED trials per method; SwitchFunc's all abandoned at 0 switches, 4HMMs' third abandoned."""
    rows = []
    for method in METHODS:
        for k in range(3):
            abandoned = method == "SwitchFunc" or (method == "4HMMs" and k == 2)
            rows.append(
                {
                    "method": method,
                    "task": "COMBINED",
                    "speed": "self_selected",
                    "trial_id": f"c{k}",
                    "n_switches": 0 if abandoned else k + 1,
                    "run_time_s": 2.0 if abandoned else 8.0 + k,
                    "error_s": 1.0,
                    "accuracy": 0.5 if abandoned else 0.9 - 0.1 * k,
                    "ended": "abandoned" if abandoned else "completed",
                    "stopped_at_s": 4.2 + k if abandoned else float("nan"),
                }
            )
    return pl.DataFrame(rows)


def _row(table, label):
    return next(row for row in table.rows if row[0] == label)


def test_per_trial_table_has_an_ended_row_and_a_completed_average():
    table = et.per_trial_table(_metrics(), "4HMMs", "COMBINED")
    assert table.header[-2:] == ("Avg.", "Avg. completed")
    assert _row(table, "Ended") == ("Ended", "completed", "completed", "abandoned at 6.20 s", "2/3 completed", "")
    switches = _row(table, "No. of switching")
    assert switches[1:4] == ("1", "2", "0") and switches[4] == "1.00" and switches[5] == "1.50"
    assert any("intent onset" in note for note in table.notes)


def _timed_out(metrics: pl.DataFrame) -> pl.DataFrame:
    """2HMMs_RotTra's second trial stopped by the simulator's cap at 82.44 s (run long, accuracy low)."""
    hit = (pl.col("method") == "2HMMs_RotTra") & (pl.col("trial_id") == "c1")
    return metrics.with_columns(
        ended=pl.when(hit).then(pl.lit("timed_out")).otherwise(pl.col("ended")),
        stopped_at_s=pl.when(hit).then(82.44).otherwise(pl.col("stopped_at_s")),
        accuracy=pl.when(hit).then(0.2).otherwise(pl.col("accuracy")),
    )


def test_a_timed_out_trial_is_not_counted_completed_anywhere():
    metrics = _timed_out(_metrics())
    per_trial = et.per_trial_table(metrics, "2HMMs_RotTra", "COMBINED")
    assert _row(per_trial, "Ended")[1:] == ("completed", "timed out at 82.44 s", "completed", "2/3 completed", "")
    summary = et.summary_table(metrics, "accuracy", 20, "accuracy", "Accuracy", 100, 1)
    header = list(summary.header)
    rottra = _row(summary, "2HMMs_RotTra")
    assert rottra[header.index("COMBINED completed")] == "2/3"
    assert rottra[header.index("COMBINED mean")] == f"{100 * np.mean([0.9, 0.7]):.1f}"  # the capped trial left out
    assert rottra[header.index("COMBINED mean (all trials)")] == f"{100 * np.mean([0.9, 0.2, 0.7]):.1f}"
    stopped = next(note for note in summary.notes if note.startswith("Trials that stopped short"))
    assert "timed out: 1 (2HMMs_RotTra COMBINED c1; caps 82.44 s)" in stopped
    assert "abandoned: 4 (4HMMs COMBINED c2, SwitchFunc COMBINED c0" in stopped
    behaviour = bt.behaviour_table(
        pl.DataFrame({"task": ["ROTATION"], "setting": ["self_selected"], "ended": ["completed"], "speed": [0.3]}), metrics, None
    )
    assert _row(behaviour, "Closed-loop trials completed, 2HMMs_RotTra")[1:] == ("COMBINED 2/3 (1 timed out)", "all", "67 %")
    # and the tests between methods leave it out, as they leave the abandoned ones out
    assert completed_only(metrics).filter(pl.col("method") == "2HMMs_RotTra").height == 2


def test_summary_counts_completions_and_ranks_on_completed_trials():
    table = et.summary_table(_metrics(), "n_switches", 19, "switches", "Switches", 1, 2)
    header = list(table.header)
    cols = {
        name: header.index(f"COMBINED {name}") for name in ("completed", "mean", "deviation", "mean (all trials)", "deviation (all trials)")
    }
    switchfunc = _row(table, "SwitchFunc")
    # the old table showed SwitchFunc's 0.00 ± 0.00 as its COMBINED result
    assert switchfunc[cols["completed"]] == "0/3" and switchfunc[cols["mean"]] == "–"
    assert switchfunc[cols["mean (all trials)"]] == "0.00"
    four = _row(table, "4HMMs")
    assert four[cols["completed"]] == "2/3" and four[cols["mean"]] == "1.50" and four[cols["mean (all trials)"]] == "1.00"
    assert four[cols["deviation"]] == f"{np.std([1, 2], ddof=1):.2f}"
    assert any("Overall pools the trials of the 3 tasks" in note for note in table.notes)


def test_speeds_table_states_n_runs():
    speeds = pl.DataFrame(
        {
            "trial_id": ["t0", "t0", "t1", "t1", "f0", "f1"],
            "recognizer": ["4HMMs", "SwitchFunc", "4HMMs", "SwitchFunc", "fixed", "fixed"],
            "task": ["TRANSLATION"] * 4 + ["ROTATION"] * 2,
            "setting": ["self_selected"] * 4 + ["fast"] * 2,
            "ended": ["completed", "abandoned", "completed", "completed", "completed", "completed"],
            "speed": [0.10, 0.02, 0.12, 0.11, 0.7, 0.72],
        }
    )
    table = bt.speeds_table(speeds)
    translation = _row(table, "Translation (cm/s)")
    assert translation[1:4] == (f"{np.mean([10, 2, 12, 11]):.2f}", f"{np.std([10, 2, 12, 11], ddof=1):.2f}", "4")
    assert _row(table, "Rotation (rad/s)")[4:7] == ("0.71", f"{np.std([0.7, 0.72], ddof=1):.2f}", "2")
    assert "translation self-selected: 1" in table.notes[-1]


def test_behaviour_table_holds_speeds_force_and_completions_against_the_thesis():
    speeds = pl.DataFrame(
        {
            "task": ["TRANSLATION"] * 3 + ["ROTATION"] * 2,
            "setting": ["self_selected"] * 3 + ["fast"] * 2,
            "ended": ["completed"] * 5,
            "speed": [0.10, 0.12, 0.14, 0.7, 0.72],
        }
    )
    table = bt.behaviour_table(speeds, _metrics(), (10.0, 5.0))
    translation = _row(table, "Self-selected translation speed (cm/s)")
    assert translation[1] == f"12.00 ± {np.std([10, 12, 14], ddof=1):.2f} (n = 3)"
    assert translation[2] == "15.83 ± 1.73" and translation[3] == f"{100 * (12 / 15.83 - 1):+.0f} %"
    assert _row(table, "Self-selected rotation speed (rad/s)")[1:] == ("x", "0.34 ± 0.05", "x")  # no runs
    assert _row(table, "|F| mu, training campaigns (N)")[1:] == ("10.00", "9.13", "+10 %")
    assert _row(table, "Closed-loop trials completed, 4HMMs")[1:] == ("COMBINED 2/3 (1 abandoned)", "all", "67 %")
    assert _row(table, "Closed-loop trials completed, SwitchFunc")[3] == "0 %"
    assert not any(row[0].startswith("|F|") for row in bt.behaviour_table(speeds, _metrics(), None).rows)
    # Each method's own runs: where a pooled speed falls short comes out.
    by_method = bt.behaviour_table(
        speeds.with_columns(recognizer=pl.Series(["4HMMs", "4HMMs", "SwitchFunc", None, None])), _metrics(), None
    )
    assert _row(by_method, "Self-selected translation speed, 4HMMs's runs (cm/s)")[1] == f"11.00 ± {np.std([10, 12], ddof=1):.2f} (n = 2)"
    assert _row(by_method, "Self-selected translation speed, SwitchFunc's runs (cm/s)")[1:] == ("x", "15.83 ± 1.73", "x")
    assert not any("2HMMs_OnlyImp's runs" in row[0] for row in by_method.rows)


def test_behaviour_table_counts_the_learned_force_ceilings_per_method():
    speeds = pl.DataFrame({"task": ["ROTATION"] * 2, "setting": ["self_selected"] * 2, "ended": ["completed"] * 2, "speed": [0.3, 0.32]})
    metrics = _metrics()
    assert not any("force ceiling" in row[0] for row in bt.behaviour_table(speeds, metrics, None).rows)  # older metrics
    ceilings = [
        "rotation:11.067" if m == "SwitchFunc" and k < 2 else ("rotation:4.2" if m == "SwitchFunc" else "")
        for m, k in zip(metrics["method"], [0, 1, 2] * (metrics.height // 3))
    ]
    table = bt.behaviour_table(speeds, metrics.with_columns(force_ceiling=pl.Series(ceilings)), None)
    assert _row(table, "Closed-loop trials with a learned force ceiling, SwitchFunc")[1:] == ("COMBINED 3/3 (4.20–11.07 N)", "x", "100 %")
    assert _row(table, "Closed-loop trials with a learned force ceiling, 4HMMs")[1:] == ("COMBINED 0/3 (none)", "x", "0 %")
    one = bt.behaviour_table(
        speeds,
        metrics.with_columns(
            force_ceiling=pl.Series(
                ["rotation:16.725" if m == "4HMMs" and k == 0 else "" for m, k in zip(metrics["method"], [0, 1, 2] * (metrics.height // 3))]
            )
        ),
        None,
    )
    assert _row(one, "Closed-loop trials with a learned force ceiling, 4HMMs")[1:] == ("COMBINED 1/3 (16.73 N)", "x", "33 %")


def test_tests_table_names_its_family_and_marks_from_holm():
    metrics = _metrics()
    tests = pairwise_tests(completed_only(metrics), "accuracy", list(METHODS))
    table = et.tests_table(tests, "welch_tests", "Tests", "closed-loop", ("COMBINED",))
    assert "Welch p (Holm)" in table.header and "Pairs" in table.header and "Wilcoxon p" in table.header
    family = next(note for note in table.notes if note.startswith("Holm's correction"))
    assert "closed-loop tests of one metric" in family and "accuracy: 12 tests (6 pairs × 2 groups" in family
    switchfunc_rows = [row for row in table.rows if "SwitchFunc" in row[2:4]]
    assert all(row[-1] == "no" for row in switchfunc_rows)
    # one task: Overall is the same trials again, said so (not "the trials of the 1 tasks")
    assert any("Overall holds the trials of the one task (COMBINED)" in note for note in table.notes)
    two = et.tests_table(tests, "welch_tests", "Tests", "closed-loop", ("ROTATION", "COMBINED"))
    assert any("Overall pools the trials of the 2 tasks" in note for note in two.notes)


def test_latency_table_counts_changes_that_needed_no_new_decision_apart():
    latencies = pl.DataFrame(
        {
            "method": ["4HMMs"] * 4,
            "task": ["ROTATION", "ROTATION", "COMBINED", "COMBINED"],
            "intent": ["rotation", "rotation", "translation", "rotation"],
            "change_needed": [False, False, True, True],
            "latency_s": [float("nan"), float("nan"), 0.4, 0.8],
        }
    )
    table = et.latency_table(latencies)
    rotation = next(row for row in table.rows if row[:2] == ("4HMMs", "ROTATION"))
    # the old table counted both onsets as changes detected after 0.00 s
    assert rotation[2:5] == ("0", "2", "–")
    overall = next(row for row in table.rows if row[:2] == ("4HMMs", "Overall"))
    assert overall[2:6] == ("2", "2", "100.0", "0.60")
    assert any("No change needed" in note for note in table.notes)
    assert table.header[2:4] == ("Changes needing a new decision", "No change needed")


def test_tables_without_end_reasons_count_every_trial_completed():
    metrics = _metrics().drop("ended", "stopped_at_s")
    table = et.summary_table(metrics, "accuracy", 20, "accuracy", "Accuracy", 100, 1)
    assert _row(table, "SwitchFunc")[table.header.index("COMBINED completed")] == "3/3"
    assert _row(et.per_trial_table(metrics, "SwitchFunc", "COMBINED"), "Ended")[1:4] == ("completed",) * 3


@pytest.mark.parametrize("task", ["ROTATION", "TRANSLATION"])
def test_fast_slow_trial_tables_have_an_ended_row(task):
    metrics = _metrics().with_columns(pl.lit(task).alias("task"))
    table = et.fast_slow_trials_table(metrics, task)
    assert _row(table, "Ended")[-1] == "3/3 completed"
