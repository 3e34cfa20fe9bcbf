"""``uuvsim bench``: ND-MPC, paper scenario, MuJoCo, scaling and environment figures."""

from __future__ import annotations

import json

HELP = (
    "measure the ND-MPC solver, the paper scenario, the MuJoCo fleet, fleet scaling and the "
    "dm_control environment"
)


def add_arguments(parser) -> None:
    """Add this command's arguments to ``parser``."""
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--sizes",
        default="5,10,20,50",
        help="fleet sizes for the scaling figures (default 5,10,20,50)",
    )
    parser.add_argument(
        "--runs",
        type=int,
        default=3,
        help="runs of the paper scenario, of the MuJoCo fleet and of each fleet size (medians)",
    )
    parser.add_argument(
        "--scaling-samples", type=int, default=40, help="samples per scaling run (default 40)"
    )


def run(args) -> int:
    """Run the command."""
    from uuvsim.errors import UserError
    from uuvsim.tools.bench import BenchConfig, format_table, run_bench

    try:
        sizes = tuple(int(v) for v in args.sizes.split(","))
    except ValueError:
        raise UserError(
            f"--sizes: expected integers separated by commas, got {args.sizes!r}"
        ) from None
    if not sizes or min(sizes) < 1 or args.runs < 1 or args.scaling_samples < 1:
        raise UserError("--sizes, --runs and --scaling-samples: expected positive integers")
    config = BenchConfig(
        paper_runs=args.runs,
        scaling_sizes=sizes,
        scaling_samples=args.scaling_samples,
        scaling_runs=args.runs,
        mujoco_runs=args.runs,
        env_runs=args.runs,
    )
    report = run_bench(config)
    print(json.dumps(report, indent=1) if args.json else format_table(report))
    return 0
