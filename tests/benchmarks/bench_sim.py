"""Benchmark: real-time factor of the whole simulation loop vs bare ``mj_step`` of the same model.

Run by hand: ``python tests/benchmarks/bench_sim.py [--campaigns eval_rotation,eval_translation] [--json out.json]``.
Pinned to one core. Both numbers come from the same run and the same compiled model:
- bare: ``mj_step(m, d, nstep=substeps)`` called at the control rate, nothing else;
- loop: ``simulate_trial`` (controller, person, sensor model, recording) per trial;
- loop + MCAP: the same plus ``write_trial`` of each trial (what a campaign does).
The ratio (loop / bare) is the figure of merit; the absolute factors depend on the machine.
``load_avg_1min`` (before, after) shows whether other processes shared the machine meanwhile.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import mujoco

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from pipeline.io.mcap_writer import write_trial  # noqa: E402
from pipeline.sim import SimConfig, campaign_trial_ids, simulate_trial, trial_spec  # noqa: E402
from pipeline.sim.scene import build_scene  # noqa: E402


def bare_factor(scene, sim_seconds: float, control_hz: float) -> float:
    data = scene.new_data()
    n = int(sim_seconds * control_hz)
    step, model, substeps = mujoco.mj_step, scene.model, scene.substeps
    start = time.perf_counter()
    for _ in range(n):
        step(model, data, nstep=substeps)
    return sim_seconds / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaigns", default="eval_rotation,eval_translation,fast_rotation,slow_translation,train_rotation")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3, help="best of N for each measurement")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    load_before = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    cfg = SimConfig()
    scene = build_scene(cfg)
    specs = [trial_spec(c, t, cfg, args.seed) for c in args.campaigns.split(",") for t in campaign_trial_ids(c, cfg)]
    best_loop = best_total = best_bare = 0.0
    simulated = 0.0
    messages = 0
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            loop_wall = write_wall = simulated = 0.0
            messages = 0
            for i, spec in enumerate(specs):
                start = time.perf_counter()
                trial = simulate_trial(spec, cfg, args.seed, None, scene)
                middle = time.perf_counter()
                write_trial(Path(tmp) / f"{i}.mcap", trial)
                end = time.perf_counter()
                loop_wall += middle - start
                write_wall += end - middle
                simulated += len(trial.wrench) / cfg.robot.control_hz
                messages += len(trial.wrench) + len(trial.pose) + len(trial.human_wrench) + len(trial.object_pose) + len(trial.joints)
            best_loop = max(best_loop, simulated / loop_wall)
            best_total = max(best_total, simulated / (loop_wall + write_wall))
            best_bare = max(best_bare, bare_factor(scene, simulated, cfg.robot.control_hz))
    result = {
        "trials": len(specs),
        "simulated_s": round(simulated, 1),
        "messages_per_pass": messages,
        "bare_mj_step_rtf": round(best_bare, 1),
        "loop_rtf": round(best_loop, 1),
        "loop_and_mcap_rtf": round(best_total, 1),
        "loop_over_bare": round(best_loop / best_bare, 3),
        "loop_and_mcap_over_bare": round(best_total / best_bare, 3),
        "physics_dt_s": cfg.servo.physics_dt_s,
        "substeps": scene.substeps,
        "load_avg_1min": [load_before, os.getloadavg()[0] if hasattr(os, "getloadavg") else None],
    }
    print(json.dumps(result, indent=2))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
