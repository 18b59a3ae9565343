"""The ``campaign`` job: fly (or resume) a Monte Carlo campaign, summarize it, report it.

:func:`finish` writes ``summary.json`` of the runs finished so far
(:func:`~mpc_docking.campaign.runner.finish_campaign`) and then renders ``report.pdf``
(:mod:`mpc_docking.report.campaign`, which reads the summary and the rows only); the command
line and :func:`mpc_docking.api.run_campaign` share it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mpc_docking.campaign.results import ResultStore
from mpc_docking.campaign.runner import finish_campaign
from mpc_docking.campaign.spec import CampaignSpec


def finish(spec: CampaignSpec, store: ResultStore, out_text: str, *, report: bool = True,
           check_not_dockable: int = 0,
           log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """``summary.json`` (and with ``report``, ``report.pdf``) of the rows in ``store``;
    returns the summary.  ``out_text``: the ``--out`` as given (for the re-fly commands);
    ``check_not_dockable``: see :func:`~mpc_docking.campaign.runner.finish_campaign`."""
    summary, table = finish_campaign(spec, store, out_text, check_not_dockable=check_not_dockable,
                                     log=log)
    if report:
        from mpc_docking.report.campaign import write_campaign_report

        write_campaign_report(store.root, summary, table, spec.scenario)
    return summary
