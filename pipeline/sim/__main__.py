"""``python -m pipeline.sim``: simulate a campaign (or some of its trials) into MCAP files.

    python -m pipeline.sim trials --campaign eval_rotation [--groups 4 --group 0]
    python -m pipeline.sim simulate --campaign eval_rotation --out-dir raw/sim/eval_rotation \
        --seed 1 [--sim-config '{"servo": {"lag_s": 0.1}}'] [--trials id1,id2 | --groups 4 --group 0]

``--sim-config`` is the ``sim:`` section of the workflow config as JSON. Bad input exits 2 with
one line on stderr; progress (one line per trial) goes to stderr.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from ..config import load_json_arg
from ..errors import PipelineError
from .campaign import CAMPAIGNS, campaign_trial_ids, run_campaign, trial_groups
from .config import sim_config_from_dict


def _selected(args, cfg) -> list[str]:
    if getattr(args, "trials", ""):
        return [t for t in args.trials.split(",") if t]
    if args.groups:
        groups = trial_groups(args.campaign, cfg, args.groups)
        if not 0 <= args.group < len(groups):
            raise PipelineError("command line", "--group", f"expected 0..{len(groups) - 1}, got {args.group}")
        return groups[args.group]
    return campaign_trial_ids(args.campaign, cfg)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipeline.sim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="verb", required=True)
    for verb in ("trials", "simulate"):
        p = sub.add_parser(verb)
        p.add_argument("--campaign", required=True, choices=sorted(CAMPAIGNS))
        p.add_argument("--sim-config", default="{}")
        p.add_argument("--groups", type=int, default=0)
        p.add_argument("--group", type=int, default=0)
        if verb == "simulate":
            p.add_argument("--out-dir", type=Path, required=True)
            p.add_argument("--seed", type=int, required=True)
            p.add_argument("--trials", default="")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    try:
        cfg = sim_config_from_dict(load_json_arg(args.sim_config, "--sim-config"))
        if args.verb == "trials":
            print("\n".join(_selected(args, cfg)))
        else:
            run_campaign(args.campaign, args.out_dir, cfg, args.seed, _selected(args, cfg))
    except PipelineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
