"""Robustness campaigns: Monte Carlo certificates and falsification, on Dask.

A campaign runs one case with some controllers over an uncertainty set (disturbance
families, initial states inside the constraint set, gains) and answers one of two
questions:

``montecarlo``
    How often is the constraint violated? ``N`` independent members (given, or derived
    from ``epsilon`` and ``delta``, :func:`~.statistics.sample_size`), the violation rate
    with its Clopper-Pearson interval, and a certificate when none violates.
``falsify``
    How close to a bound can the set push the vessel? Differential evolution minimises
    the robustness ``rho`` (:mod:`.robustness`) within a simulation budget, next to a
    random-sampling baseline of the same budget; the worst case is written as a case file.

Modules: :mod:`.spec` (file format and validation, built-ins in ``builtin/``),
:mod:`.statistics`, :mod:`.sampling`, :mod:`.robustness`, :mod:`.falsification`,
:mod:`.backend` (the one call into the simulators), :mod:`.execution` (Dask),
:mod:`.cluster` (checks of ``--workers`` and ``--scheduler``), :mod:`.storage` (Parquet,
resume), :mod:`.folder` (staging, the lock), :mod:`.report`, :mod:`.run` (the driver).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_attributes

if TYPE_CHECKING:  # pragma: no cover - for type checkers only
    from .run import ProgressState, run_campaign
    from .spec import (
        BUILTIN_CAMPAIGNS,
        Campaign,
        CampaignError,
        campaign_from_toml,
        campaign_text,
        list_campaigns,
        load_campaign,
    )
    from .statistics import clopper_pearson, sample_size

#: Where each public name lives; loaded on first access, so that the light
#: :mod:`.cluster` checks of ``campaign run`` do not import the simulators.
_LAZY = {
    "ProgressState": ".run",
    "run_campaign": ".run",
    "BUILTIN_CAMPAIGNS": ".spec",
    "Campaign": ".spec",
    "CampaignError": ".spec",
    "campaign_from_toml": ".spec",
    "campaign_text": ".spec",
    "list_campaigns": ".spec",
    "load_campaign": ".spec",
    "clopper_pearson": ".statistics",
    "sample_size": ".statistics",
}

__all__ = [
    "BUILTIN_CAMPAIGNS",
    "Campaign",
    "CampaignError",
    "ProgressState",
    "campaign_from_toml",
    "campaign_text",
    "clopper_pearson",
    "list_campaigns",
    "load_campaign",
    "run_campaign",
    "sample_size",
]

__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)
