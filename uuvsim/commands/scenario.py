"""``uuvsim scenario``: the scenario format -- its reference, its JSON schema, or a check."""

from __future__ import annotations

from uuvsim.commands import add_overrides

HELP = "print the scenario reference or JSON schema, or check a scenario file"


def add_arguments(parser):
    """Add this command's arguments to ``parser``."""
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--reference", action="store_true", help="every section and field, as Markdown"
    )
    what.add_argument("--schema", action="store_true", help="the JSON schema of a scenario")
    what.add_argument("--check", metavar="SCENARIO", help="validate a scenario file and say so")
    add_overrides(parser, help="with --check: override a value first")


def run(args) -> int:
    """Run the command."""
    if args.reference:
        from uuvsim.scenario_reference import scenario_reference

        print(scenario_reference(), end="")
    elif args.schema:
        import json

        from uuvsim.scenario import Scenario

        print(json.dumps(Scenario.model_json_schema(), indent=1))
    else:
        from uuvsim.scenario import load_scenario, scenario_path

        scenario = load_scenario(scenario_path(args.check), args.overrides)
        print(
            f"{scenario.source}: valid; {len(scenario.vehicles)} vehicles, "
            f"{len(scenario.formation.slots)} slots, {scenario.mission.samples} samples, "
            f"plant {scenario.plant.kind}, localization {scenario.localization.filter}"
        )
    return 0
