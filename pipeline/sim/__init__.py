"""MuJoCo testbed of the thesis (sections 3.1–3.5): robot admittance, wrench sensing, a human partner.

Entry points: :func:`run_campaign`, :func:`campaign_trial_ids`, :func:`simulate_trial`,
:func:`fixed_mode`, :func:`sim_config_from_dict`; see DESIGN.md "The testbed in simulation".
"""

from .campaign import (
    CAMPAIGNS,
    TrialSpec,
    campaign_trial_ids,
    fixed_mode,
    run_campaign,
    run_loop,
    simulate_trial,
    trial_groups,
    trial_spec,
)
from .config import SimConfig, sim_config_from_dict

__all__ = [
    "CAMPAIGNS",
    "SimConfig",
    "TrialSpec",
    "campaign_trial_ids",
    "fixed_mode",
    "run_campaign",
    "run_loop",
    "sim_config_from_dict",
    "simulate_trial",
    "trial_groups",
    "trial_spec",
]
