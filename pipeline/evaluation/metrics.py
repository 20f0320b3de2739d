"""Per-trial metrics of a decision stream against the intent (thesis section 3.5, eq. 27).

All functions take per-tick arrays of equal length (one entry per 40 ms tick):
``decided`` ('rotation'/'translation') and ``intent`` ('rotation'/'translation'/'rest').

Definitions used throughout:
- the **run** is the ticks from the first to the last tick whose intent is not ``rest``, both
  ends inclusive; run time = its length × 40 ms. It starts at **intent onset** (the first tick
  of the person's planned motion, as the protocol's ``/intent/truth`` says), not at the board's
  motion onset, which usually follows it by the person's reaction and the robot's lag; it ends at
  the last non-rest tick: the end of the path, or the moment an abandoned trial's person gave
  up (the intent turns to rest then);
- **switches** are changes of the decided mode between consecutive ticks inside the run;
- **error duration** = ticks inside the run where the decision differs from a non-rest intent, × 40 ms;
- **accuracy** = 1 − error / run time;
- **intent changes** are the run's first tick (onset) and every later tick where a new non-rest
  intent begins. A change **needs a change of decision** when the decision in force when it
  happens (that of the tick before it; at a recording's first tick, that tick's own) differs
  from the new intent; otherwise it is ``no_change_needed`` (e.g. a ROTATION trial's onset when
  the recognizer already says rotation from its initial decision);
- **detection latency** (not in the thesis) of each change that needs a change of decision:
  time from the change to the first tick whose decision matches the new intent and keeps
  matching for at least ``hold_s``, searched within that intent's stretch; NaN if never.
  Changes that need no change of decision get no latency (NaN, flagged).
- how a trial **ended** (:func:`trial_ending`): ``completed`` only when every attempt ended with
  its path done; ``abandoned`` when the simulated person gave up (the recording's end reason
  ``patience``), with the time the intent turned to rest; ``timed_out`` when the simulator's cap
  on a trial's duration stopped the recording before every attempt had ended, with the time it
  stopped (the cap). A recording without end reasons (real data) counts as completed.

An ``unknown`` intent (a recorded tick that no label covers) counts as rest everywhere: such a
tick is not scored, and a run starts at the first labelled tick, not at the recording's first.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.core.catalog import TICK_S

COMPLETED, ABANDONED, TIMED_OUT = "completed", "abandoned", "timed_out"
# The simulator's end reasons of an attempt (pipeline/sim/person.py): its path done, or the person gave up.
PATH_DONE, GAVE_UP = "path_done", "patience"


@dataclass(frozen=True)
class IntentChange:
    """One change of intent inside the run.

    Attributes
    ----------
    tick : int
        Index of the first tick of the new intent.
    intent : str
        The new intent.
    change_needed : bool
        Whether the decision in force at ``tick`` differed from ``intent`` (module docstring).
    latency_s : float
        Detection latency (s) when a change was needed; NaN when never detected, and NaN for a
        change that needed none.
    """

    tick: int
    intent: str
    change_needed: bool
    latency_s: float


@dataclass(frozen=True)
class TrialMetrics:
    """Metrics of one trial (module docstring). ``latencies_s``: the changes that needed a change
    of decision only, in order; ``changes``: every intent change, flagged."""

    n_switches: int
    run_time_s: float
    error_s: float
    accuracy: float
    latencies_s: tuple[float, ...]
    changes: tuple[IntentChange, ...] = ()

    @property
    def n_no_change_needed(self) -> int:
        return sum(not c.change_needed for c in self.changes)


def _labels(intent) -> np.ndarray:
    """The intent with ``unknown`` (no label) read as ``rest``: not scored (module docstring)."""
    intent = np.asarray(intent)
    return np.where(intent == "unknown", "rest", intent) if (intent == "unknown").any() else intent


def run_bounds(intent: np.ndarray) -> tuple[int, int] | None:
    """First and last tick (inclusive) whose intent is not rest; None if the intent is rest throughout."""
    active = np.flatnonzero(_labels(intent) != "rest")
    return (int(active[0]), int(active[-1])) if len(active) else None


def count_switches(decided: np.ndarray) -> int:
    """Changes of decision between consecutive entries of ``decided``."""
    decided = np.asarray(decided)
    return int((decided[1:] != decided[:-1]).sum())


def intent_changes(intent: np.ndarray) -> list[int]:
    """Ticks where a new non-rest intent begins inside the run (the onset first)."""
    intent = _labels(intent)
    bounds = run_bounds(intent)
    if bounds is None:
        return []
    first, last = bounds
    return [first] + [i for i in range(first + 1, last + 1) if intent[i] != intent[i - 1] and intent[i] != "rest"]


def change_latencies(decided: np.ndarray, intent: np.ndarray, hold_s: float = 0.2, tick_s: float = TICK_S) -> list[IntentChange]:
    """Every intent change of the run, whether it needed a change of decision, and its latency (module docstring)."""
    decided, intent = np.asarray(decided), _labels(intent)
    changes = intent_changes(intent)
    if not changes:
        return []
    last = run_bounds(intent)[1]
    hold = max(1, int(round(hold_s / tick_s)))
    out = []
    for start in changes:
        target = intent[start]
        in_force = decided[start - 1] if start > 0 else decided[start]
        if in_force == target:
            out.append(IntentChange(start, str(target), False, float("nan")))
            continue
        end = start
        while end + 1 <= last and intent[end + 1] == target:
            end += 1
        match = decided[start : end + 1] == target
        found = float("nan")
        for i in range(len(match) - hold + 1):
            if match[i : i + hold].all():
                found = i * tick_s
                break
        out.append(IntentChange(start, str(target), True, found))
    return out


def detection_latencies(decided: np.ndarray, intent: np.ndarray, hold_s: float = 0.2, tick_s: float = TICK_S) -> list[float]:
    """Latency (s) of every intent change of the run that needed a change of decision (module docstring).

    Changes whose new intent the decision already held are left out (see :func:`change_latencies`).
    """
    return [c.latency_s for c in change_latencies(decided, intent, hold_s, tick_s) if c.change_needed]


def trial_metrics(decided: np.ndarray, intent: np.ndarray, hold_s: float = 0.2, tick_s: float = TICK_S) -> TrialMetrics:
    """Switches, run time, error duration, accuracy and latencies of one trial (module docstring).

    A trial whose intent is rest throughout has no run: 0 switches, run and error time 0, accuracy NaN.
    """
    decided, intent = np.asarray(decided), _labels(intent)
    if decided.shape != intent.shape:
        raise ValueError(f"decided and intent must have the same length (got {decided.shape}, {intent.shape})")
    bounds = run_bounds(intent)
    if bounds is None:
        return TrialMetrics(0, 0.0, 0.0, float("nan"), ())
    first, last = bounds
    d, i = decided[first : last + 1], intent[first : last + 1]
    run_time = (last - first + 1) * tick_s
    error = float(((d != i) & (i != "rest")).sum()) * tick_s
    changes = tuple(change_latencies(decided, intent, hold_s, tick_s))
    return TrialMetrics(
        n_switches=count_switches(d),
        run_time_s=round(run_time, 9),
        error_s=round(error, 9),
        accuracy=1.0 - error / run_time,
        latencies_s=tuple(c.latency_s for c in changes if c.change_needed),
        changes=changes,
    )


def trial_ending(
    end_reasons: str | Sequence[str] | None, intent: np.ndarray, t_s: np.ndarray, n_attempts: int | None = None, tick_s: float = TICK_S
) -> tuple[str, float]:
    """How a trial ended: ``("completed", nan)``, ``("abandoned", t)`` or ``("timed_out", t)``.

    Parameters
    ----------
    end_reasons : str, sequence of str or None
        The recording's end reason per attempt that ended (the simulator's ``end_reason``
        metadata, comma-separated: ``path_done`` or ``patience``). None (a recording without one,
        e.g. real data) counts as completed. An attempt the recording stopped in has no reason.
    intent : ndarray, shape (n_ticks,)
    t_s : ndarray, shape (n_ticks,)
        The trial clock (s) of each tick.
    n_attempts : int, optional
        Attempts the trial planned (the simulator's ``n_attempts``); None: at least one.

    Returns
    -------
    ended : str
        ``abandoned`` if any attempt ended by ``patience``; else ``timed_out`` if fewer attempts
        ended than were planned (the simulator's duration cap stopped the recording first); else
        ``completed``.
    stopped_at_s : float
        Abandoned: the trial clock (s) when the intent turned to rest at the end of the first
        abandoned attempt, ``t_s`` of that attempt's last non-rest tick + one tick (attempts are
        matched in order to the stretches of non-rest intent; when the recording has fewer
        stretches than end reasons, the run's end is taken). Timed out: the recording's end, its
        last tick + one tick (the cap). NaN for a completed trial.
    """
    if end_reasons is None:
        return COMPLETED, float("nan")
    reasons = [r.strip() for r in (end_reasons.split(",") if isinstance(end_reasons, str) else end_reasons)]
    reasons = [r for r in reasons if r]
    t_s = np.asarray(t_s, dtype=float)
    if GAVE_UP not in reasons:
        if len(reasons) >= max(1, n_attempts or 1) and all(r == PATH_DONE for r in reasons):
            return COMPLETED, float("nan")
        return TIMED_OUT, round(float(t_s[-1]) + tick_s, 9) if len(t_s) else float("nan")
    intent = _labels(intent)
    active = intent != "rest"
    ends = np.flatnonzero(active & ~np.append(active[1:], False))  # last tick of each non-rest stretch
    if len(ends) == 0:
        return ABANDONED, float("nan")
    k = reasons.index(GAVE_UP)
    end = ends[k] if k < len(ends) else ends[-1]
    return ABANDONED, round(float(t_s[end]) + tick_s, 9)
