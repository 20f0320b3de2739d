"""A method's recognizer and SwitchFunc's parameters: the factory the closed loop, the replay and the
evaluation load recognizers through.

- ``fit_switchfunc``: f0 = μ − σ/2 and δ = σ of F = sqrt(fx² + fy²) over the labelled (non-rest)
  ticks of the frames it is given (thesis eqs. 24–26); the workflow gives it the campaigns of
  ``recognizers.switchfunc.campaigns`` (default the rotation- and translation-mode training
  campaigns), and the parameter file records them.
- ``load_recognizer`` / ``recognizers_for``: a method's recognizer from its selected model files.
"""

from __future__ import annotations

import json
import math
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

import polars as pl

from pipeline.core.catalog import METHODS
from pipeline.core.errors import ConfigError, PipelineError
from pipeline.core.fileio import atomic_path
from pipeline.io.frames import read_frames
from pipeline.recognize.recognizers import Recognizer, SwitchFuncParams, build_recognizer

# The thesis' own values (section 4.4), used where no training forces exist (the kuka2016 log).
THESIS_SWITCHFUNC = SwitchFuncParams(f0=6.47, delta=5.33, mu=9.13, sigma=5.33)


@dataclass(frozen=True)
class RecognizerConfig:
    """``recognizers:`` of the config: initial decision and the window warm-up policy."""

    initial: str = "rotation"
    warmup: str = "zeros"

    @staticmethod
    def from_dict(d: dict) -> "RecognizerConfig":
        cfg = RecognizerConfig(d.get("initial", "rotation"), d.get("warmup", "zeros"))
        if cfg.initial not in ("rotation", "translation"):
            raise ConfigError("config", "recognizers.initial", f"expected rotation or translation, got {cfg.initial!r}")
        if cfg.warmup not in ("zeros", "wait"):
            raise ConfigError("config", "recognizers.warmup", f"expected zeros or wait, got {cfg.warmup!r}")
        return cfg


def labelled_ticks(frames: pl.DataFrame) -> pl.DataFrame:
    """Ticks whose intent is rotation or translation (the ones SwitchFunc is fitted on)."""
    return frames.filter(pl.col("intent").cast(pl.String).is_in(["rotation", "translation"]))


def fit_switchfunc(frames: pl.DataFrame) -> SwitchFuncParams:
    """f0 = μ − σ/2, δ = σ of F = sqrt(fx² + fy²) (N) over every labelled tick of ``frames`` (thesis eqs. 24–26)."""
    labelled = labelled_ticks(frames)
    if labelled.height < 2:
        raise PipelineError("switchfunc", "frames", "expected labelled (non-rest) ticks to fit f0 and δ, got none")
    return SwitchFuncParams.from_forces(labelled["fx"].to_numpy(), labelled["fy"].to_numpy())


def write_switchfunc(
    params: SwitchFuncParams, path: str | Path, source: str, campaigns: list[str] | None = None, n_ticks: int | None = None
) -> None:
    """The parameter file: f0, delta, mu, sigma (N), a ``source`` sentence, and, when fitted, the
    ``campaigns`` and the number of labelled ticks (``n_ticks``) they were fitted on."""
    body = {"f0": params.f0, "delta": params.delta, "mu": params.mu, "sigma": params.sigma, "source": source}
    if campaigns is not None:
        body["campaigns"] = list(campaigns)
    if n_ticks is not None:
        body["n_ticks"] = int(n_ticks)
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(body, indent=1, sort_keys=True) + "\n")


def switchfunc_note(path: str | Path) -> str:
    """One sentence for the notes of the tables that use SwitchFunc: its parameters and what they were fitted on."""
    params = read_switchfunc(path)
    body = json.loads(Path(path).read_text())
    campaigns = body.get("campaigns")
    if campaigns:
        ticks = f"{body['n_ticks']} " if "n_ticks" in body else ""
        fitted = f"over the {ticks}labelled (non-rest) ticks of {', '.join(campaigns)} (config recognizers.switchfunc.campaigns)"
    else:
        fitted = f"({body.get('source', 'source not recorded')})"
    return (
        f"SwitchFunc: f0 = μ − σ/2 = {params.f0:.2f} N, δ = σ = {params.delta:.2f} N (translation once F > "
        f"f0 + δ = {params.f0 + params.delta:.2f} N, rotation once F < f0), from μ = {params.mu:.2f} N and "
        f"σ = {params.sigma:.2f} N of F = √(fx² + fy²) {fitted}; the thesis had μ = 9.13 N, σ = 5.33 N, f0 + δ = 11.80 N."
    )


def read_switchfunc(path: str | Path) -> SwitchFuncParams:
    try:
        body = json.loads(Path(path).read_text())
        params = SwitchFuncParams(float(body["f0"]), float(body["delta"]), float(body["mu"]), float(body["sigma"]))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise PipelineError(path, "", f"expected SwitchFunc parameters f0, delta, mu, sigma ({exc})") from None
    if not (math.isfinite(params.f0) and math.isfinite(params.delta) and params.delta >= 0):
        raise PipelineError(path, "delta", f"expected finite f0 and delta >= 0, got {params.f0}, {params.delta}")
    return params


def load_recognizer(
    method: str, models_dir: str | Path | None, cfg: RecognizerConfig, switchfunc: SwitchFuncParams | None = None
) -> Recognizer:
    """The recognizer of ``method`` from its selected models (``processed/<dataset>/models/<method>``)."""
    return build_recognizer(method, models_dir, cfg.initial, cfg.warmup, switchfunc)


def recognizers_for(methods, models_root: str | Path, cfg: RecognizerConfig, switchfunc: SwitchFuncParams | None) -> list[Recognizer]:
    folders = {m: METHODS[m].folder if m in METHODS else m for m in methods}  # an unknown name is refused by the loader
    return [load_recognizer(m, Path(models_root) / folders[m] if folders[m] else None, cfg, switchfunc) for m in methods]


def run_fit_switchfunc(frames_paths, output: str | Path, trials: Collection[str] | None = None) -> SwitchFuncParams:
    """Fit SwitchFunc on the labelled ticks of ``frames_paths`` (of ``trials`` only, if given) and write the parameter file.

    The campaigns recorded in the file are the frames files' folder names
    (``processed/sim/<campaign>/frames.parquet``), in the order given.
    """
    frames = read_frames(frames_paths, trials)
    params = fit_switchfunc(frames)
    campaigns = [Path(p).parent.name for p in frames_paths]
    write_switchfunc(params, output, "labelled ticks of " + ", ".join(campaigns), campaigns, labelled_ticks(frames).height)
    return params
