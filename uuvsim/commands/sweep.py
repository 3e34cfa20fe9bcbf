"""``uuvsim sweep``: many cases of one scenario on a local process pool or Dask."""

from __future__ import annotations

import sys
from pathlib import Path

from uuvsim.commands import add_overrides

HELP = "run a campaign of cases (grid x seeds x random faults) and summarise it"


def add_arguments(parser) -> None:
    """Add this command's arguments to ``parser``."""
    parser.add_argument("scenario", help="scenario file, or the name of one in scenarios/")
    parser.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2",
        help="a dotted scenario key and its values; several --grid make a product",
    )
    parser.add_argument("--seeds", type=int, default=1, help="seeds per grid point (default 1)")
    parser.add_argument(
        "--random-faults",
        metavar="SPEC",
        default=None,
        help="draw each case's faults from its seed, e.g. comm=1,recoverable=1,unrecoverable=1 "
        "(replaces the scenario's faults; see uuvsim/campaign/random_faults.py)",
    )
    parser.add_argument(
        "--random-fleets",
        metavar="A:B",
        default=None,
        help="draw each case's formation tree and vehicles (A to B of them) from its seed, e.g. "
        "5:12 or 5:12,depth=3 (replaces the scenario's fleet; see "
        "uuvsim/campaign/random_fleets.py)",
    )
    parser.add_argument("--backend", choices=("local", "dask"), default="local")
    parser.add_argument("--scheduler", default=None, help="Dask scheduler address (dask backend)")
    parser.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: CPUs)"
    )
    add_overrides(parser, help="override a scenario value in every case")
    parser.add_argument("--out", default=None, help="output folder (a new one, or see --resume)")
    parser.add_argument(
        "--resume",
        metavar="DIR",
        default=None,
        help="finish the campaign in DIR (the same command that started it): run only the cases "
        "it lacks",
    )
    parser.add_argument(
        "--keep-logs",
        action="store_true",
        help="keep each case's metrics.json and trajectory.nc in DIR/cases/NNNN/ (sent back by "
        "the workers)",
    )
    parser.add_argument("--no-plot", action="store_true", help="skip the summary plot")
    parser.add_argument("--quiet", action="store_true", help="no progress or summary")


def run(args) -> int:
    """Run the command; exit status 3 if any case ended in an error (the others are kept)."""
    from uuvsim.campaign import Workers, build_cases, parse_grid, run_campaign
    from uuvsim.campaign.random_faults import parse_fault_spec
    from uuvsim.campaign.random_fleets import parse_fleet_spec
    from uuvsim.campaign.store import check_folder
    from uuvsim.errors import EXIT_CASES_FAILED, UserError
    from uuvsim.progress import Progress
    from uuvsim.scenario import load_scenario, scenario_path

    if args.seeds < 1:
        raise UserError(f"--seeds: expected a positive integer, got {args.seeds}")
    if args.scheduler and args.backend != "dask":
        raise UserError("--scheduler needs --backend dask")
    if args.resume and args.out and Path(args.out) != Path(args.resume):
        raise UserError(f"--out {args.out}: expected the --resume folder {args.resume} or none")
    out = args.resume or args.out
    if out is None:
        raise UserError("--out: expected an output folder (or --resume DIR)")
    base = load_scenario(scenario_path(args.scenario), args.overrides)  # a bad file: exit 2
    check_folder(Path(out), resume=bool(args.resume))  # before any work: results never lost
    if not args.quiet:
        for warning in base.warnings():
            print(f"sweep: warning: {base.source}: {warning}", file=sys.stderr)
    spec = parse_fault_spec(args.random_faults) if args.random_faults else None
    fleets = parse_fleet_spec(args.random_fleets) if args.random_fleets else None
    if not args.quiet:
        print(f"sweep: building the cases of {args.scenario} ...", file=sys.stderr, flush=True)
    campaign = build_cases(
        scenario_path(args.scenario),
        parse_grid(args.grid),
        args.seeds,
        spec,
        args.overrides,
        random_fleets=fleets,
    )
    campaign.keep_logs = args.keep_logs
    bar = None

    def started(todo: int, done: int) -> None:
        nonlocal bar
        if not args.quiet and done:
            print(
                f"sweep: {done} cases already in {out}; running the other {todo}", file=sys.stderr
            )
        bar = Progress(todo, "sweep", "case", enabled=not args.quiet)

    try:
        rows, summary, run_info = run_campaign(
            campaign,
            out,
            Workers(args.backend, args.workers, args.scheduler),
            resume=bool(args.resume),
            plot=not args.no_plot,
            started=started,
            progress=lambda: bar.update(1),
        )
    finally:
        if bar is not None:
            bar.close()
    if not args.quiet:
        print(_summary_text(summary, run_info, Path(out)))
        warning = _identical_seeds(rows)
        if warning:
            print(warning, file=sys.stderr)
    if summary["errors"]:
        first = "; ".join(summary["error_messages"][:3])
        print(
            f"uuvsim sweep: completed with errors: {summary['errors']} of {summary['cases']} "
            f"cases ({first})",
            file=sys.stderr,
        )
        return EXIT_CASES_FAILED
    return 0


def _identical_seeds(rows: list[dict]) -> str | None:
    """A warning when every seed of a grid point gave the same result (nothing in it is random)."""
    from uuvsim.campaign.summary import comparable

    by_point: dict[str, set[str]] = {}
    for row in comparable(rows):
        point = {k: v for k, v in row.items() if k.startswith("grid.")}
        result = {k: v for k, v in row.items() if k not in ("case", "seed", "traceback")}
        by_point.setdefault(repr(sorted(point.items())), set()).add(repr(sorted(result.items())))
    seeds_per_point = len(rows) / max(len(by_point), 1)
    if seeds_per_point > 1 and all(len(results) == 1 for results in by_point.values()):
        return (
            "sweep: warning: every seed gave the same result: nothing in this scenario is drawn "
            "from the seed (try --random-faults, --random-fleets, LOC's sensor noise or LAN losses)"
        )
    return None


def _summary_text(s: dict, run: dict, out: Path) -> str:
    def fmt(v, spec=".3f"):
        return "-" if v is None else format(v, spec)

    settle = s["settling_samples"] or {}
    sep = s["min_separation_3d"] or {}
    flat = s["min_separation"] or {}
    lines = [
        f"{s['cases']} cases ({run['cases_run']} run now on {run['backend']} in "
        f"{run['wall_s']:.1f} s, {fmt(run['cases_per_minute'], '.1f')} cases/min, workers' "
        f"peak memory {fmt(run['worker_peak_rss_mb'], '.0f')} MB): "
        f"{s['completed']} completed, {s['errors']} errors; success rate {fmt(s['success_rate'])}",
        f"  collisions {s['collisions']}; min separation min {fmt(sep.get('min'))}, "
        f"median {fmt(sep.get('median'))} (horizontal only: {s['horizontal_close_approaches']} "
        f"cases closer than the collision distance, min {fmt(flat.get('min'))})",
        f"  {s['reconfigurations']} reconfigurations, re-formation rate "
        f"{fmt(s['reformation_rate'])}; settling median {fmt(settle.get('median'), '.0f')}, "
        f"p90 {fmt(settle.get('p90'), '.0f')}, max {fmt(settle.get('max'), '.0f')} samples; "
        "re-formed within "
        + ", ".join(f"{n}: {fmt(share)}" for n, share in s["reformed_within"].items())
        + "; of those left undisturbed as long: "
        + ", ".join(
            f"{n}: {fmt(w['share'])} of {w['reconfigurations']}"
            for n, w in s["reformed_within_undisturbed"].items()
        ),
        f"  solver failures {s['solver_failures']} in {s['cases_with_solver_failures']} cases; "
        f"standstill in {s['standstill_cases']} cases ({s['standstill_cases_over_5']} longer "
        f"than 5 samples, longest {s['standstill_longest']}), {s['deadlock_breaks']} deadlock "
        f"breaks; FTC disagreements {s['disagreements']}; median mission delay "
        f"{fmt((s['mission_delay_s'] or {}).get('median'), '.0f')} s",
    ]
    for msg in s["error_messages"][:5]:
        lines.append(f"  error: {msg}")
    lines.append(f"  wrote {out}/summary.json, cases.csv, cases.json, cases.jsonl, campaign.json")
    return "\n".join(lines)
