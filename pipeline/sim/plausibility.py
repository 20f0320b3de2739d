"""Plausibility of the simulated trials against the thesis (Table 21, μ/σ of section 3.4, run times).

``python -m pipeline.sim.plausibility [--seed N]`` simulates in memory (no files) and prints a
Markdown table. Speeds are measured as the thesis' Table 21 can be read: net rotation (rad) or
translation of R (cm) from motion onset to rest, divided by that run time.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterable

import numpy as np

from ..trial import TrialData
from .campaign import campaign_trial_ids, fixed_mode, simulate_trial, trial_spec
from .config import SimConfig
from .scene import build_scene

THESIS = {
    "rotation_self_selected": (0.34, 0.05, "rad/s"),
    "translation_self_selected": (15.83, 1.73, "cm/s"),
    "rotation_fast": (0.76, 0.04, "rad/s"),
    "translation_slow": (7.42, 0.58, "cm/s"),
}
# Run-time averages (s) of Tables 5-18 (per method: 2HMMs_OnlyImp, 2HMMs_RotTra, 4HMMs, SwitchFunc).
THESIS_RUN_TIMES = {
    "ROTATION": (8.74, 8.3, 9.25, 11.54),
    "TRANSLATION": (8.28, 7.40, 7.77, 6.24),
    "COMBINED": (11.86, 10.18, 10.07, 9.93),
    "fast ROTATION": (4.02,),
    "slow TRANSLATION": (7.69,),
}
THESIS_FORCE = (9.13, 5.33)  # N, μ and σ of sqrt(fx² + fy²)


def motion_interval(trial: TrialData, smooth_s: float = 0.1, still_m_s: float = 0.01,
                    still_rad_s: float = 0.03) -> tuple[int, int] | None:
    """First and last 100 Hz sample index at which the board moves (H speed or yaw rate over threshold)."""
    t = trial.pose.t_ns / 1e9
    dt = float(np.median(np.diff(t)))
    pos = trial.pose.position[:, :2]
    yaw = np.unwrap(trial.pose.yaw())
    n = max(1, round(smooth_s / dt))
    kernel = np.ones(n) / n
    v = np.convolve(np.hypot(*np.diff(pos, axis=0).T) / dt, kernel, mode="same")
    w = np.convolve(np.abs(np.diff(yaw)) / dt, kernel, mode="same")
    moving = np.flatnonzero((v > still_m_s) | (w > still_rad_s))
    if len(moving) == 0:
        return None
    return int(moving[0]), int(moving[-1]) + 1


def trial_speed(trial: TrialData) -> tuple[float, float, float] | None:
    """(rotation speed rad/s, translation speed of R cm/s, run time s) of a one-attempt trial."""
    span = motion_interval(trial)
    if span is None:
        return None
    i, j = span
    t = trial.pose.t_ns / 1e9
    run = t[j] - t[i]
    yaw = np.unwrap(trial.pose.yaw())
    dist = np.hypot(*(trial.pose.position[j, :2] - trial.pose.position[i, :2]))
    return abs(yaw[j] - yaw[i]) / run, 100 * dist / run, run


def force_magnitude(trials: Iterable[TrialData], cfg: SimConfig, moving_only: bool = True) -> np.ndarray:
    """sqrt(fx² + fy²) of the calibrated wrench at the 25 Hz ticks (N), optionally outside 'rest'."""
    out = []
    for trial in trials:
        f = trial.wrench.force[::4] + [cfg.robot.calibration_fx, cfg.robot.calibration_fy, 0.0]
        ticks = trial.wrench.t_ns[::4]
        if moving_only:
            idx = np.searchsorted(trial.intent.t_ns, ticks, side="right") - 1
            keep = np.array([trial.intent.values[k] != "rest" for k in idx])
            f = f[keep]
        out.append(np.hypot(f[:, 0], f[:, 1]))
    return np.concatenate(out) if out else np.zeros(0)


def plausibility(cfg: SimConfig, seed: int) -> dict:
    """Simulate the campaigns in memory and measure speeds, run times, force magnitudes, sim speed."""
    scene = build_scene(cfg)
    runs = {  # (campaign, hook): the eval tasks with the robot held in the matching mode
        "rotation_self_selected": ("eval_rotation", fixed_mode("rotation")),
        "translation_self_selected": ("eval_translation", fixed_mode("translation")),
        "rotation_fast": ("fast_rotation", None),
        "translation_slow": ("slow_translation", None),
        "combined_impedance": ("eval_combined", fixed_mode("impedance")),
    }
    result: dict = {"speeds": {}, "run_times": {}, "end_reasons": {}}
    simulated = wall = 0.0
    for key, (campaign, hook) in runs.items():
        speeds = []
        reasons = []
        for trial_id in campaign_trial_ids(campaign, cfg):
            start = time.perf_counter()
            trial = simulate_trial(trial_spec(campaign, trial_id, cfg, seed), cfg, seed, hook, scene)
            wall += time.perf_counter() - start
            simulated += len(trial.wrench) / cfg.robot.control_hz
            reasons.append(trial.metadata["end_reason"])
            measured = trial_speed(trial)
            if measured is not None:
                speeds.append(measured)
        arr = np.array(speeds)
        result["speeds"][key] = {"rotation_rad_s": (arr[:, 0].mean(), arr[:, 0].std(ddof=1)),
                                 "translation_cm_s": (arr[:, 1].mean(), arr[:, 1].std(ddof=1))}
        result["run_times"][key] = (arr[:, 2].mean(), arr[:, 2].std(ddof=1))
        result["end_reasons"][key] = {r: reasons.count(r) for r in sorted(set(reasons))}
    forces = {}
    for campaign in ("train_impedance", "train_rotation", "train_translation"):
        trials = [simulate_trial(trial_spec(campaign, t, cfg, seed), cfg, seed, None, scene)
                  for t in campaign_trial_ids(campaign, cfg)]
        f = force_magnitude(trials, cfg)
        forces[campaign] = (float(f.mean()), float(f.std()))
        simulated += sum(len(t.wrench) for t in trials) / cfg.robot.control_hz
    result["force_magnitude"] = forces
    result["realtime_factor_no_io"] = simulated / wall if wall else float("nan")
    return result


def format_plausibility(result: dict) -> str:
    lines = ["| setting | simulated | thesis (Table 21) |", "| --- | --- | --- |"]
    for key, (mean, sd, unit) in THESIS.items():
        quantity = "rotation_rad_s" if unit == "rad/s" else "translation_cm_s"
        m, s = result["speeds"][key][quantity]
        lines.append(f"| {key} | {m:.2f} ± {s:.2f} {unit} | {mean} ± {sd} {unit} |")
    lines += ["", "| task | simulated run time (s) | thesis averages (s) | end reasons |", "| --- | --- | --- | --- |"]
    names = {"rotation_self_selected": "ROTATION", "translation_self_selected": "TRANSLATION",
             "rotation_fast": "fast ROTATION", "translation_slow": "slow TRANSLATION", "combined_impedance": "COMBINED"}
    for key, (m, s) in result["run_times"].items():
        lines.append(f"| {names[key]} ({key}) | {m:.2f} ± {s:.2f} | {', '.join(map(str, THESIS_RUN_TIMES[names[key]]))} "
                     f"| {result['end_reasons'][key]} |")
    lines += ["", "| training campaign | sqrt(fx²+fy²) μ ± σ (N), moving ticks | thesis μ, σ |", "| --- | --- | --- |"]
    for campaign, (m, s) in result["force_magnitude"].items():
        lines.append(f"| {campaign} | {m:.2f} ± {s:.2f} | {THESIS_FORCE[0]}, {THESIS_FORCE[1]} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    print(format_plausibility(plausibility(SimConfig(), args.seed)))


if __name__ == "__main__":
    main()
