"""The summary file of the cross-validated variant (2HMMs_CV) and the sentence the tables say of it."""

from __future__ import annotations

import json
from pathlib import Path

from pipeline.core.catalog import CV_METHOD
from pipeline.core.errors import PipelineError
from pipeline.core.catalog import TICK_MS

CV_FORMAT = "pipeline.cv_variant/1"
THESIS_ACCURACY = 95.8  # Table 8: 2HMMs_RotTra, 5 states, L = 25, features ty, tz, fx


def pct(value: float) -> str:
    """A fraction as a percentage with one decimal."""
    return f"{100 * value:.1f}"


def cv_variant_note(path: str | Path) -> str:
    """One sentence for the tables that show 2HMMs_CV: what it is, where it was chosen and trained."""
    path = Path(path)
    try:
        body = json.loads(path.read_text(encoding="utf-8"))
        if body.get("format") != CV_FORMAT:
            raise ValueError(f"format {body.get('format')!r}")
        selected, trained = body["selected_on"], body["trained_on"]
        n_train = sum(trained["windows"]["train"].values())
        test = body["test_accuracy"]
        text = (
            f"{CV_METHOD} (beyond the thesis): the variant {body['variant']} (features {', '.join(body['features'])}; "
            f"window L = {body['window']} ticks = {body['window'] * TICK_MS} ms; the thesis' L = 25 ticks = 1 s), "
            f"selected by grouped cross-validation on the kuka2016 train split (cv {pct(selected['cv_accuracy'])} %, "
            f"held-out real windows {pct(selected['test_accuracy'])} %; thesis Table 8: {THESIS_ACCURACY} % with L = 25), "
            f"then fitted on the {n_train} train-split windows of {Path(trained['file']).parent.name} in the "
            f"{' and '.join(trained['conditions'])} condition(s)"
        )
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise PipelineError(path, "", f"expected a train-variant summary ({CV_FORMAT}) ({exc})") from None
    return text + (f" (its test windows there: {pct(test)} %)." if test is not None else ".")
