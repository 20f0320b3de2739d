"""MuJoCo testbed of the thesis (sections 3.1–3.5): robot admittance, wrench sensing, a human partner.

Entry points: :func:`run_campaign`, :func:`campaign_trial_ids`, :func:`simulate_trial`,
:func:`fixed_mode`, :func:`sim_config_from_dict`; see DESIGN.md "The testbed in simulation".

The campaign names are imported on first use, so reading the configuration
(``pipeline.sim.config``, e.g. when Snakemake starts) does not load MuJoCo or scipy.signal.
"""

from pipeline.sim.config import SimConfig, sim_config_from_dict

_FROM_CAMPAIGN = (
    "CAMPAIGNS",
    "TrialSpec",
    "campaign_trial_ids",
    "fixed_mode",
    "run_campaign",
    "run_loop",
    "simulate_trial",
    "trial_groups",
    "trial_spec",
)

__all__ = ["SimConfig", "sim_config_from_dict", *_FROM_CAMPAIGN]


def __getattr__(name: str):
    if name in _FROM_CAMPAIGN:
        from pipeline.sim import campaign

        return getattr(campaign, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
