"""Per-trial metrics of a decision stream against the intent (thesis section 3.5, eq. 27).

All functions take per-tick arrays of equal length (one entry per 40 ms tick):
``decided`` ('rotation'/'translation') and ``intent`` ('rotation'/'translation'/'rest').

Definitions used throughout (README, "Metrics"):
- the **run** is the ticks from the first to the last tick whose intent is not ``rest``
  (motion onset to rest), both ends inclusive; run time = its length × 40 ms;
- **switches** are changes of the decided mode between consecutive ticks inside the run;
- **error duration** = ticks inside the run where the decision differs from a non-rest intent, × 40 ms;
- **accuracy** = 1 − error / run time;
- **detection latency** (not in the thesis) of each change of intent inside the run (onset
  included): time from the change to the first tick whose decision matches the new intent and
  keeps matching for at least ``hold_s``, searched within that intent's stretch; NaN if never.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TICK_S = 0.04


@dataclass(frozen=True)
class TrialMetrics:
    n_switches: int
    run_time_s: float
    error_s: float
    accuracy: float
    latencies_s: tuple[float, ...]


def run_bounds(intent: np.ndarray) -> tuple[int, int] | None:
    """First and last tick (inclusive) whose intent is not rest; None if the person never moved."""
    active = np.flatnonzero(np.asarray(intent) != "rest")
    return (int(active[0]), int(active[-1])) if len(active) else None


def count_switches(decided: np.ndarray) -> int:
    decided = np.asarray(decided)
    return int((decided[1:] != decided[:-1]).sum())


def intent_changes(intent: np.ndarray) -> list[int]:
    """Ticks where a new non-rest intent begins inside the run (the onset first)."""
    intent = np.asarray(intent)
    bounds = run_bounds(intent)
    if bounds is None:
        return []
    first, last = bounds
    return [first] + [i for i in range(first + 1, last + 1) if intent[i] != intent[i - 1] and intent[i] != "rest"]


def detection_latencies(decided: np.ndarray, intent: np.ndarray, hold_s: float = 0.2, tick_s: float = TICK_S) -> list[float]:
    """Latency (s) of every change of intent within the run, onset included (module docstring)."""
    decided, intent = np.asarray(decided), np.asarray(intent)
    changes = intent_changes(intent)
    if not changes:
        return []
    last = run_bounds(intent)[1]
    hold = max(1, int(round(hold_s / tick_s)))
    latencies = []
    for start in changes:
        target = intent[start]
        end = start
        while end + 1 <= last and intent[end + 1] == target:
            end += 1
        match = decided[start:end + 1] == target
        found = np.nan
        for i in range(len(match) - hold + 1):
            if match[i:i + hold].all():
                found = i * tick_s
                break
        latencies.append(found)
    return latencies


def trial_metrics(decided: np.ndarray, intent: np.ndarray, hold_s: float = 0.2, tick_s: float = TICK_S) -> TrialMetrics:
    """Switches, run time, error duration, accuracy and latencies of one trial."""
    decided, intent = np.asarray(decided), np.asarray(intent)
    if decided.shape != intent.shape:
        raise ValueError(f"decided and intent must have the same length (got {decided.shape}, {intent.shape})")
    bounds = run_bounds(intent)
    if bounds is None:
        return TrialMetrics(0, 0.0, 0.0, float("nan"), ())
    first, last = bounds
    d, i = decided[first:last + 1], intent[first:last + 1]
    run_time = (last - first + 1) * tick_s
    error = float(((d != i) & (i != "rest")).sum()) * tick_s
    return TrialMetrics(
        n_switches=count_switches(d),
        run_time_s=round(run_time, 9),
        error_s=round(error, 9),
        accuracy=1.0 - error / run_time,
        latencies_s=tuple(detection_latencies(decided, intent, hold_s, tick_s)),
    )
