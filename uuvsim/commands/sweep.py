"""``uuvsim sweep``: many cases of one scenario on a local process pool or Dask."""

from __future__ import annotations

import time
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
        "(replaces the scenario's faults; see uuvsim/campaign_faults.py)",
    )
    parser.add_argument(
        "--random-fleets",
        metavar="A:B",
        default=None,
        help="draw each case's formation tree and vehicles (A to B of them) from its seed, e.g. "
        "5:12 or 5:12,depth=3 (replaces the scenario's fleet; see uuvsim/campaign_fleets.py)",
    )
    parser.add_argument("--backend", choices=("local", "dask"), default="local")
    parser.add_argument("--scheduler", default=None, help="Dask scheduler address (dask backend)")
    parser.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: CPUs)"
    )
    add_overrides(parser, help="override a scenario value in every case")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--no-plot", action="store_true", help="skip the summary plot")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")


def run(args) -> int:
    """Run the command."""
    from tqdm import tqdm

    from uuvsim.campaign_faults import parse_fault_spec
    from uuvsim.campaign_fleets import parse_fleet_spec
    from uuvsim.errors import UserError
    from uuvsim.scenario import scenario_path
    from uuvsim.sweep import build_cases, parse_grid, run_dask, run_local, summarize, write_results

    if args.seeds < 1:
        raise UserError(f"--seeds: expected a positive integer, got {args.seeds}")
    if args.scheduler and args.backend != "dask":
        raise UserError("--scheduler needs --backend dask")
    spec = parse_fault_spec(args.random_faults) if args.random_faults else None
    fleets = parse_fleet_spec(args.random_fleets) if args.random_fleets else None
    cases = build_cases(
        scenario_path(args.scenario),
        parse_grid(args.grid),
        args.seeds,
        spec,
        args.overrides,
        random_fleets=fleets,
    )
    bar = tqdm(total=len(cases), desc="sweep", unit="case", disable=args.quiet)
    t0 = time.perf_counter()
    try:
        if args.backend == "dask":
            rows = run_dask(cases, args.scheduler, args.workers, progress=lambda: bar.update(1))
        else:
            rows = run_local(cases, args.workers, progress=lambda: bar.update(1))
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    summary = summarize(rows)
    summary["backend"] = args.backend
    summary["wall_s"] = wall
    out = Path(args.out)
    write_results(rows, summary, out, plot=not args.no_plot)
    if not args.quiet:
        print(_summary_text(summary, out))
    return 0


def _summary_text(s: dict, out: Path) -> str:
    def fmt(v, spec=".3f"):
        return "-" if v is None else format(v, spec)

    settle = s["settling_samples"] or {}
    sep = s["min_separation_3d"] or {}
    flat = s["min_separation"] or {}
    lines = [
        f"{s['cases']} cases on {s['backend']} in {s['wall_s']:.1f} s: {s['completed']} completed, "
        f"{s['errors']} errors; success rate {fmt(s['success_rate'])}",
        f"  collisions {s['collisions']}; min separation min {fmt(sep.get('min'))}, "
        f"median {fmt(sep.get('median'))} (horizontal only: {s['horizontal_close_approaches']} "
        f"cases closer than the collision distance, min {fmt(flat.get('min'))})",
        f"  {s['reconfigurations']} reconfigurations, re-formation rate "
        f"{fmt(s['reformation_rate'])}; settling median {fmt(settle.get('median'), '.0f')}, "
        f"p90 {fmt(settle.get('p90'), '.0f')}, max {fmt(settle.get('max'), '.0f')} samples; "
        "re-formed within "
        + ", ".join(f"{n}: {fmt(share)}" for n, share in s["reformed_within"].items()),
        f"  solver failures {s['solver_failures']} in {s['cases_with_solver_failures']} cases; "
        f"standstill in {s['standstill_cases']} cases ({s['standstill_cases_over_5']} longer "
        f"than 5 samples, longest {s['standstill_longest']}), {s['deadlock_breaks']} deadlock "
        f"breaks; FTC disagreements {s['disagreements']}; median mission delay "
        f"{fmt((s['mission_delay_s'] or {}).get('median'), '.0f')} s",
    ]
    for msg in s["error_messages"][:5]:
        lines.append(f"  error: {msg}")
    lines.append(f"  wrote {out}/cases.csv, cases.json, summary.json, summary.png")
    return "\n".join(lines)
