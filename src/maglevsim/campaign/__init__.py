"""Virtual-testing campaigns: Monte-Carlo datasets of scenarios, on this machine or a Dask cluster.

A campaign file (:mod:`~maglevsim.campaign.spec`) names a base scenario, a count, a seed and the
distributions of any scenario quantity by its dotted path; every scenario draws from its own seed
(:mod:`~maglevsim.campaign.draws`), runs with measurement noise (:mod:`~maglevsim.campaign.worker`),
and is committed to one HDF5 dataset (:mod:`~maglevsim.campaign.store`) by the process that runs
the campaign (:mod:`~maglevsim.campaign.execute`); :mod:`~maglevsim.campaign.scoring` scores
monitoring estimators over it, side by side, and :mod:`~maglevsim.campaign.report` reports them;
:mod:`~maglevsim.campaign.status` says how far a dataset is, also while a run writes it.

::

    from maglevsim.campaign import load_campaign, run_campaign, score_campaign
    summary = run_campaign(load_campaign("campaign.toml"), "dataset.h5")     # or scheduler="tcp://..."
    scores = score_campaign("dataset.h5", "model", workers=2)              # .per_scenario, .by_quantity
    campaign_status("dataset.h5")       # from another process, while it runs: .done, .pending, .rate_per_minute
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .execute import CampaignSummary, run_campaign
    from .report import campaign_report
    from .scoring import CampaignScores, score_campaign, score_campaign_methods
    from .spec import Campaign, Vary, campaign_from_text, load_campaign
    from .status import CampaignStatus, campaign_status
    from .store import CampaignStore, read_table, read_text, recover_store

# name -> the module that defines it; imported on first access (PEP 562), so that a worker process,
# which imports only maglevsim.campaign.worker, does not import the driver, the scoring and the report
_LAZY = {
    "CampaignSummary": ".execute", "run_campaign": ".execute",
    "campaign_report": ".report",
    "CampaignScores": ".scoring", "score_campaign": ".scoring", "score_campaign_methods": ".scoring",
    "Campaign": ".spec", "Vary": ".spec", "campaign_from_text": ".spec", "load_campaign": ".spec",
    "CampaignStatus": ".status", "campaign_status": ".status",
    "CampaignStore": ".store", "read_table": ".store", "read_text": ".store", "recover_store": ".store",
}

__all__ = ["Campaign", "Vary", "load_campaign", "campaign_from_text", "run_campaign", "CampaignSummary",
           "CampaignStore", "read_table", "read_text", "recover_store", "score_campaign", "score_campaign_methods", "CampaignScores",
           "campaign_report", "CampaignStatus", "campaign_status"]


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'maglevsim.campaign' has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name], __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
