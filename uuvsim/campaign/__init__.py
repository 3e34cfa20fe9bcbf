"""Campaigns: many cases of a scenario (grid x seeds x random fleets and faults).

- :mod:`~uuvsim.campaign.random_faults`, :mod:`~uuvsim.campaign.random_fleets`: random faults
  and fleets drawn from a seed;
- :mod:`~uuvsim.campaign.cases`: the cases, resolved on the client into data a worker can run;
- :mod:`~uuvsim.campaign.backends`: a local process pool or Dask;
- :mod:`~uuvsim.campaign.store`: the campaign's folder, one row stored per finished case;
- :mod:`~uuvsim.campaign.summary`: what the rows add up to.

:func:`run_campaign` ties them together, as ``uuvsim sweep`` does.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from uuvsim.campaign.backends import run_dask, run_local
from uuvsim.campaign.cases import Campaign, build_cases, parse_grid
from uuvsim.campaign.store import CampaignStore
from uuvsim.campaign.summary import summarize, write_results
from uuvsim.errors import UserError

__all__ = ["Campaign", "Workers", "build_cases", "parse_grid", "run_campaign"]


@dataclass(frozen=True)
class Workers:
    """Where a campaign's cases run.

    Parameters
    ----------
    backend : {"local", "dask"}
        A local process pool, or Dask.
    count : int, optional
        Worker processes of the local pool or the ``LocalCluster`` (default: one per CPU).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``); none: a ``LocalCluster``.
    """

    backend: str = "local"
    count: int | None = None
    scheduler: str | None = None


def run_campaign(
    campaign: Campaign,
    out: str | Path,
    workers: Workers | None = None,
    resume: bool = False,
    plot: bool = True,
    started: Callable[[int, int], None] | None = None,
    progress: Callable[[], None] | None = None,
) -> tuple[list[dict], dict, dict]:
    """Run the cases of ``campaign`` not yet in ``out`` and summarise them all.

    Parameters
    ----------
    campaign : Campaign
        From :func:`~uuvsim.campaign.cases.build_cases`.
    out : str or Path
        The campaign's folder (:class:`~uuvsim.campaign.store.CampaignStore`).
    workers : Workers, optional
        Where the cases run (default: a local process pool, one worker per CPU).
    resume : bool
        Continue the campaign already in ``out``, running only the cases it lacks.
    plot : bool
        Draw ``summary.png``.
    started : callable, optional
        Called with (cases to run, cases already done) before any case runs.
    progress : callable, optional
        Called once per case finished.

    Returns
    -------
    rows : list of dict
        Every case's row, in case order, as stored.
    summary : dict
        :func:`~uuvsim.campaign.summary.summarize` of the rows (as in ``summary.json``).
    run : dict
        This run's entry in ``campaign.json`` (backend, wall time, cases per minute).
    """
    workers = workers or Workers()
    store = CampaignStore(Path(out), campaign, resume=resume)
    done = store.done()
    todo = [c for c in campaign.cases if c.index not in done]
    if started:
        started(len(todo), len(done))

    peak_mb = []

    def on_row(row: dict) -> None:
        peak_mb.append(row.get("worker_peak_rss_mb") or 0.0)
        store.append(row)
        if progress:
            progress()

    t0 = time.perf_counter()
    if todo and workers.backend == "dask":
        run_dask(campaign, todo, workers.scheduler, workers.count, on_row)
    elif todo:
        run_local(campaign, todo, workers.count, on_row)
    run = store.record_run(
        workers.backend,
        workers.count,
        len(todo),
        time.perf_counter() - t0,
        max(peak_mb, default=None),
    )
    stored = store.done()  # the rows as stored: the same whether run at once or resumed
    missing = [c.index for c in campaign.cases if c.index not in stored]
    if missing:  # cannot happen unless the folder was edited while the campaign ran
        raise UserError(f"{store.rows_file}: expected a row for every case, missing {missing[:5]}")
    rows = [stored[c.index] for c in campaign.cases]
    summary = summarize(rows)
    write_results(rows, summary, Path(out), plot=plot)
    return rows, summary, run
