"""Where the cases run: a pool of local worker processes, or Dask (a LocalCluster or a scheduler).

Both backends run the same :func:`~uuvsim.campaign.cases.run_case` in separate worker processes
and hand each row to ``on_row`` as it completes, so that the caller can store it at once. A case
depends on nothing but its definition, so its metrics are the same on either backend, and running
it twice (after a worker is lost) gives the same row.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from uuvsim.campaign.cases import Campaign, Case, case_columns, code_version, run_case
from uuvsim.errors import UserError

OnRow = Callable[[dict], None]

WORKER_FAILED = "worker failed"  #: the start of the error of a case whose worker died


def failed_row(case: Case, why: str) -> dict:
    """The row of a case that no worker returned a result for."""
    return {**case_columns(case), "status": "error", "error": f"{WORKER_FAILED}: {why}"}


def run_local(
    campaign: Campaign,
    cases: list[Case] | None = None,
    workers: int | None = None,
    on_row: OnRow | None = None,
) -> list[dict]:
    """Run ``cases`` (default: all of the campaign's) on local worker processes.

    A worker process that dies (killed, out of memory, a crash in native code) breaks the pool;
    the cases not yet done are run again on a fresh one. If a pool breaks before any case
    completes, the rest run one per pool, so that only the case that kills its worker is lost
    (as an error row).

    Returns
    -------
    list of dict
        The rows of ``cases``, in case order.
    """
    cases = list(campaign.cases if cases is None else cases)
    rows: dict[int, dict] = {}
    pending = cases
    isolate = False
    while pending:
        groups = [[c] for c in pending] if isolate else [pending]
        progressed = False
        for group in groups:
            broken = _pool_run(campaign, group, 1 if isolate else workers, rows, on_row)
            progressed |= len(broken) < len(group)
            if isolate:
                for case in broken:  # this case alone killed its worker
                    rows[case.index] = failed_row(case, "the worker process died on this case")
                    if on_row:
                        on_row(rows[case.index])
        pending = [c for c in cases if c.index not in rows]
        if not progressed:
            isolate = True
    return [rows[c.index] for c in cases]


def _pool_run(campaign, cases, workers, rows, on_row) -> list[Case]:
    """Run ``cases`` on one pool; return those left undone because the pool broke."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    # spawn: workers start clean instead of inheriting the parent's CasADi and thread state
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(run_case, c, campaign.files, campaign.keep_logs): c for c in cases}
        try:
            for fut in as_completed(futures):
                case = futures[fut]
                rows[case.index] = fut.result()
                if on_row:
                    on_row(rows[case.index])
        except BrokenProcessPool:
            logging.getLogger(__name__).warning("a worker process died; re-running its cases")
    return [c for c in cases if c.index not in rows]


def run_dask(
    campaign: Campaign,
    cases: list[Case] | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    on_row: OnRow | None = None,
) -> list[dict]:
    """Run ``cases`` on Dask distributed: a ``LocalCluster``, or the scheduler at ``scheduler``.

    The campaign's files are sent to every worker once. Every worker must run the client's
    :func:`~uuvsim.campaign.cases.code_version`; a case whose worker is lost is rescheduled on
    another by Dask (``distributed.scheduler.allowed-failures`` times).

    Raises
    ------
    UserError
        If Dask is not installed, the scheduler cannot be reached, it has no workers, or a worker
        runs other code than the client.
    """
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise UserError(
            "--backend dask needs dask[distributed]: pip install 'uuvsim[dask]'"
        ) from None
    cases = list(campaign.cases if cases is None else cases)
    cluster = None
    # the in-process scheduler logs its life at INFO; keep that for -v (the root logger at INFO)
    dask_log = logging.getLogger("distributed")
    dask_level = dask_log.level
    if not logging.getLogger().isEnabledFor(logging.INFO):
        dask_log.setLevel(logging.WARNING)
    try:
        if scheduler is None:
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,  # one case per process: the solvers are not thread-parallel
                processes=True,
                dashboard_address=None,
            )
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout="20s")
            except OSError as err:
                raise UserError(f"--scheduler {scheduler}: cannot connect: {err}") from None
    except BaseException:
        dask_log.setLevel(dask_level)
        raise
    rows: dict[int, dict] = {}
    try:
        _check_workers(client, scheduler)
        files = client.scatter([campaign.files], broadcast=True)[0]  # one object, sent once
        futures = client.map(run_case, cases, files=files, keep_logs=campaign.keep_logs, pure=False)
        by_key = {f.key: c for f, c in zip(futures, cases, strict=True)}
        finished = as_completed(futures)
        del futures  # a result read is released on its worker (kept logs can be large)
        for fut in finished:
            case = by_key[fut.key]
            try:
                rows[case.index] = fut.result()
            except Exception as err:  # the case lost more workers than Dask allows
                rows[case.index] = failed_row(case, f"{type(err).__name__}: {err}")
            if on_row:
                on_row(rows[case.index])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        dask_log.setLevel(dask_level)
    return [rows[c.index] for c in cases]


def _check_workers(client, scheduler: str | None) -> None:
    """Every worker runs this client's code, or a one-line error naming one that does not."""
    where = f"--scheduler {scheduler}" if scheduler else "the local Dask cluster"
    try:
        client.wait_for_workers(1, timeout=60)
    except TimeoutError:
        raise UserError(f"{where}: no worker joined within 60 s") from None
    mine = code_version()
    for address, theirs in sorted(client.run(code_version).items()):
        if theirs != mine:
            raise UserError(
                f"{where}: worker {address} runs {theirs}, this client {mine}: install the same "
                "uuvsim on every worker"
            )
