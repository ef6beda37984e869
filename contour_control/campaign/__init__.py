"""Robustness campaigns: many sampled scenarios simulated together, vectorised (issue 5).

Typical use::

    spec = load_campaign("campaign.yaml")
    scenarios = spec.sample(config, n=1000)
    result = run_campaign(config, scenarios, {"raw": trajectory}, ["ccc_antsmc"], workers=4)
    rows = summarise(result)

The command line is ``contour-sim campaign`` (:mod:`contour_control.campaign.cli`);
docs/campaign.md describes the campaign file, the equality tolerance and the parallel routes.
"""

from contour_control.campaign.batch import (
    LOG_FIELDS,
    STATUS_NAMES,
    BatchResult,
    ReferenceGrid,
    simulate_batch,
)
from contour_control.campaign.report import summarise
from contour_control.campaign.runner import (
    CampaignResult,
    DaskUnavailableError,
    dask_client,
    run_campaign,
)
from contour_control.campaign.spec import (
    CampaignSpec,
    Scenario,
    ScenarioSet,
    load_campaign,
    parse_campaign,
)

__all__ = [
    "LOG_FIELDS",
    "STATUS_NAMES",
    "BatchResult",
    "CampaignResult",
    "CampaignSpec",
    "DaskUnavailableError",
    "ReferenceGrid",
    "Scenario",
    "ScenarioSet",
    "dask_client",
    "load_campaign",
    "parse_campaign",
    "run_campaign",
    "simulate_batch",
    "summarise",
]
