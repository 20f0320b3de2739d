"""How the evaluation tables write their cells: numbers to fixed decimals, and how a trial that stopped
short ended, in words."""

from __future__ import annotations

import numpy as np

# A trial's ending (pipeline.evaluation.metrics.trial_ending) other than completed, as the tables say it.
STOPPED_SHORT = {"abandoned": "abandoned", "timed_out": "timed out"}


def fixed(value: float | None, decimals: int = 2) -> str:
    """``value`` with ``decimals`` places; "–" for a missing or non-finite one."""
    return "–" if value is None or not np.isfinite(value) else f"{value:.{decimals}f}"
