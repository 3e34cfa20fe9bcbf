"""The cases of a campaign, resolved on the client and run anywhere.

A *case* is the scenario with a set of ``--set`` overrides (one point of the grid and a seed) and,
drawn from that seed, optionally a random fleet (replacing the scenario's formation and vehicles)
and random faults (replacing its faults). :func:`build_cases` resolves every case completely where
the campaign is started — the ``base`` chain merged, the overrides applied, the fleet and faults
drawn, the result validated — and keeps it as data, with the content of every file it names
(:data:`uuvsim.scenario.FILE_FIELDS`: a gridded current, LOWCTRL gains). A worker therefore needs
the same uuvsim and nothing of the client's disk: :func:`run_case` writes the files into its own
cache and runs the case. It never raises, so a case that crashes is a row with its error.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import tempfile
import time
import traceback
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from uuvsim.campaign.random_faults import RandomFaultSpec, generate_faults
from uuvsim.campaign.random_fleets import RandomFleetSpec, bounds_of, generate_fleet
from uuvsim.errors import ScenarioError, UserError


@dataclass(frozen=True)
class Case:
    """One run of a campaign, as data a worker on another host can run.

    Attributes
    ----------
    index, seed : int
        Position in the campaign and the scenario seed of this case.
    scenario : dict
        The complete validated scenario; file fields hold ``FILE_PREFIX + digest + "/" + name``.
    source : str
        Where the case came from, for messages (the scenario file, the case and its seed).
    code : str
        :func:`code_version` of the client; a worker with other code refuses the case.
    grid : dict
        This case's point of the grid (``--grid`` keys and values).
    faults, fleet : dict or None
        The random faults and fleet drawn for this case (None: the scenario's own).
    """

    index: int
    seed: int
    scenario: dict
    source: str
    code: str
    grid: dict = field(default_factory=dict)
    faults: dict | None = None
    fleet: dict | None = None


@dataclass
class Campaign:
    """The cases, the files they refer to (content by SHA-256 digest, shipped once) and options.

    ``keep_logs``: each worker returns its case's ``metrics.json`` and ``trajectory.nc`` with the
    row (:data:`LOGS_KEY`), so that no folder needs to be shared with the workers.
    """

    cases: list[Case]
    files: dict[str, bytes]
    keep_logs: bool = False

    def fingerprint(self) -> str:
        """A digest of every case's definition: two campaigns with it run the same cases."""
        digest = hashlib.sha256()
        for case in self.cases:
            digest.update(json.dumps(_definition(case), sort_keys=True, default=str).encode())
        return digest.hexdigest()


FILE_PREFIX = "campaign-file:"  #: marks a shipped file's reference inside ``Case.scenario``
LOGS_KEY = "_logs"  #: a row's log files (name -> bytes), when the campaign keeps logs


def code_version() -> str:
    """``uuvsim VERSION (DIGEST)``: the package version and a digest of its code and data.

    Two installations with the same string run a case alike; the digest catches two checkouts
    that carry the same version number.
    """
    import uuvsim
    from uuvsim.resources import ROOT

    global _CODE_VERSION
    if _CODE_VERSION is None:
        digest = hashlib.sha256()
        for folder in ("uuvsim", "controllers", "models"):
            for path in sorted((ROOT / folder).rglob("*")):
                if path.is_file() and path.suffix in {".py", ".json", ".xml", ".stl", ".obj"}:
                    digest.update(path.relative_to(ROOT).as_posix().encode())
                    digest.update(path.read_bytes())
        _CODE_VERSION = f"uuvsim {uuvsim.__version__} ({digest.hexdigest()[:12]})"
    return _CODE_VERSION


_CODE_VERSION: str | None = None


def split_values(text: str) -> list[str]:
    """Split ``V1,V2,...`` at the commas that are not inside brackets or quotes."""
    out, depth, quote, cur = [], 0, None, ""
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    out.append(cur.strip())
    return [v for v in out if v]


def parse_grid(items: Iterable[str]) -> dict[str, list[str]]:
    """``["mpc.rho_theta=0.5,1"]`` -> ``{"mpc.rho_theta": ["0.5", "1"]}``."""
    grid: dict[str, list[str]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key.strip() or not split_values(values):
            raise UserError(f"--grid: {item!r}: expected KEY=V1,V2,... with a dotted KEY")
        grid[key.strip()] = split_values(values)
    return grid


def build_cases(
    scenario: str | Path,
    grid: dict[str, list[str]] | None = None,
    seeds: int = 1,
    random_faults: RandomFaultSpec | None = None,
    overrides: Iterable[str] = (),
    random_fleets: RandomFleetSpec | None = None,
) -> Campaign:
    """Every combination of the grid with seeds ``base, base + 1, ...`` (the scenario's seed).

    With ``random_fleets`` and ``random_faults`` each case's fleet and faults are drawn from its
    seed (its grid point does not change them, so the grid compares like with like); the faults
    fall on any vehicle of the case's fleet, the main leader included.

    Raises
    ------
    UserError
        If the scenario, an override or a grid value does not validate, or a file it names cannot
        be read: before any case runs.
    """
    from uuvsim.scenario import load_scenario

    base = load_scenario(scenario, list(overrides))
    bounds = bounds_of(base) if random_fleets is not None else None
    grid = grid or {}
    keys = list(grid)
    files: dict[str, bytes] = {}
    cases = []
    for point in itertools.product(*(grid[k] for k in keys)):
        for s in range(max(seeds, 1)):
            seed = base.seed + s
            case_overrides = list(overrides) + [
                f"{k}={v}" for k, v in zip(keys, point, strict=True)
            ]
            case_overrides.append(f"seed={seed}")
            fleet = None if bounds is None else generate_fleet(random_fleets, bounds, seed)
            names = base.vehicle_names if fleet is None else [v["name"] for v in fleet["vehicles"]]
            faults = None
            if random_faults is not None:
                faults = generate_faults(random_faults, names, base.mission.samples, seed)
            index = len(cases)
            source = f"{scenario} (case {index}, seed {seed})"
            data = _resolved(load_scenario(scenario, case_overrides), fleet, faults, source)
            cases.append(
                Case(
                    index,
                    seed,
                    _ship_files(data, files, source),
                    source,
                    code_version(),
                    dict(zip(keys, point, strict=True)),
                    faults,
                    fleet,
                )
            )
    return Campaign(cases, files)


def _resolved(scenario, fleet: dict | None, faults: dict | None, source: str) -> dict:
    """The scenario as validated data, with the drawn fleet and faults in place."""
    from uuvsim.scenario import scenario_from_dict

    data = scenario.model_dump(mode="json")
    if fleet is None and faults is None:
        return data  # validated by load_scenario already
    if fleet is not None:
        first = data["vehicles"][0]  # every vehicle is of the base fleet's first one's model
        common = {"model": first["model"], "depth_m": first["depth_m"]}
        data["formation"]["slots"] = fleet["slots"]
        data["formation"].pop("pattern", None)
        data["vehicles"] = [{**common, **v} for v in fleet["vehicles"]]
    if faults is not None:
        data["faults"] = faults
    # validate here, so that a bad case stops the campaign before it is sent anywhere
    return scenario_from_dict(data, source).model_dump(mode="json")


def _ship_files(data: dict, files: dict[str, bytes], source: str) -> dict:
    """Replace each file the scenario names by a reference to its content in ``files``."""
    from uuvsim.scenario import FILE_FIELDS

    for dotted in FILE_FIELDS:
        section, key = dotted.split(".")
        table = data.get(section)
        name = table.get(key) if isinstance(table, dict) else None
        if not isinstance(name, str):
            continue
        try:
            content = Path(name).read_bytes()
        except OSError as err:
            raise ScenarioError(source, dotted, f"a file the workers can be sent: {err}") from None
        digest = hashlib.sha256(content).hexdigest()
        files[digest] = content
        table[key] = f"{FILE_PREFIX}{digest}/{Path(name).name}"
    return data


def _definition(case: Case) -> dict:
    """What makes the case what it is (everything but the client's code version)."""
    return {"index": case.index, "seed": case.seed, "scenario": case.scenario, "grid": case.grid}


def case_scenario(case: Case, files: dict[str, bytes] | None = None):
    """The validated scenario of ``case``, its shipped files written to this machine's cache."""
    from uuvsim.scenario import FILE_FIELDS, scenario_from_dict

    data = json.loads(json.dumps(case.scenario))  # a deep copy: the case stays as sent
    for dotted in FILE_FIELDS:
        section, key = dotted.split(".")
        table = data.get(section)
        ref = table.get(key) if isinstance(table, dict) else None
        if isinstance(ref, str) and ref.startswith(FILE_PREFIX):
            digest, _, name = ref.removeprefix(FILE_PREFIX).partition("/")
            if files is None or digest not in files:
                raise ScenarioError(case.source, dotted, f"the content of {name} (not sent)")
            table[key] = str(_cached_file(digest, name, files[digest]))
    return scenario_from_dict(data, case.source)


def _cached_file(digest: str, name: str, content: bytes) -> Path:
    """Write a shipped file once per machine, under its digest, and return its path."""
    path = Path(tempfile.gettempdir()) / "uuvsim-campaign-files" / digest / name
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(f".{name}.{os.getpid()}")
        partial.write_bytes(content)
        partial.replace(path)  # atomic: two workers writing the same file is harmless
    return path


def case_columns(case: Case) -> dict:
    """The columns that say which case a row is (before its metrics)."""
    row = {"case": case.index, "seed": case.seed, **{f"grid.{k}": v for k, v in case.grid.items()}}
    row["faults"] = json.dumps(case.faults, sort_keys=True) if case.faults is not None else ""
    if case.fleet is not None:
        row["fleet_shape"] = case.fleet["shape"]
        row["fleet_size"] = len(case.fleet["vehicles"])
        row["fleet"] = json.dumps(case.fleet["slots"])
    return row


def run_case(case: Case, files: dict[str, bytes] | None = None, keep_logs: bool = False) -> dict:
    """Run one case; its metrics as a flat dict. Never raises: an error is ``status = "error"``.

    Parameters
    ----------
    case : Case
        The case, as :func:`build_cases` made it.
    files : dict, optional
        The campaign's files by digest (:attr:`Campaign.files`), for a case that names one.
    keep_logs : bool
        Return the case's ``metrics.json`` and ``trajectory.nc`` in the row (:data:`LOGS_KEY`).
    """
    import resource

    row = case_columns(case)
    row["worker"] = f"{os.uname().nodename}:{os.getpid()}"
    t0 = time.perf_counter()
    try:
        if case.code != code_version():
            raise UserError(
                f"this worker runs {code_version()}, the campaign was built with {case.code}: "
                "install the same uuvsim on every worker"
            )
        from uuvsim.simulation import Simulation

        result = Simulation(case_scenario(case, files)).run()
        row.update(case_metrics(_metrics(result, row if keep_logs else None)))
        row["status"] = "ok" if result.interrupted is None else "stopped"
        row["error"] = result.interrupted or ""
    except Exception as err:  # a crashing case is data, not the end of the campaign
        row["status"] = "error"
        row["error"] = f"{type(err).__name__}: {err}".strip()
        row["traceback"] = traceback.format_exc(limit=6)
    row["wall_s"] = time.perf_counter() - t0
    # the worker's peak resident memory so far (Linux: kB): what a case needs at most
    row["worker_peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return row


def _metrics(result, row: dict | None) -> dict:
    """The run's metrics; with ``row``, its log files go into ``row[LOGS_KEY]`` as well."""
    from uuvsim.output.metrics import compute_metrics
    from uuvsim.output.run_files import write_outputs

    if row is None:
        return compute_metrics(result)
    with tempfile.TemporaryDirectory(prefix="uuvsim-case-") as folder:
        metrics = write_outputs(result, Path(folder), plot=False)
        row[LOGS_KEY] = {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir())}
    return metrics


def case_metrics(m: dict) -> dict:
    """The per-case columns from a run's ``metrics.json`` dict."""
    recs = m.get("reconfigurations", [])
    settling = [r["settling_samples"] for r in recs]
    mpc = m.get("mpc", {})
    still = m.get("standstill") or {}
    return {
        "samples": m["samples"],
        "complete": m.get("complete"),
        "min_separation": m["min_separation"],
        "min_separation_3d": m["min_separation_3d"],
        "collision_distance": m["collision_distance"],
        # depth counts: a glider passing far below another has not come near it
        "collision": bool(m["min_separation_3d"] < m["collision_distance"]),
        "initial_settling": m["initial_settling_samples"],
        "reconfigurations": len(recs),
        "reformed": sum(s is not None for s in settling),
        "max_settling": max((s for s in settling if s is not None), default=None),
        "settling": json.dumps(settling),
        # samples each reconfiguration had before the next fault or reconfiguration
        "undisturbed": json.dumps([r.get("undisturbed_samples") for r in recs]),
        "agreed": all(r.get("agreed", True) for r in recs),
        "drops": len(m.get("drops", [])),
        "mission_delay_s": m.get("mission_delay_s", 0.0),
        "standstill_samples": still.get("samples", 0),
        "standstill_longest": still.get("longest", 0),
        "mpc_solves": mpc.get("solves"),
        "mpc_failures": mpc.get("failures"),
        "mpc_fallbacks": mpc.get("fallbacks"),
        "mpc_evasions": mpc.get("evasions"),
        "mpc_deadlock_breaks": mpc.get("deadlock_breaks"),
        "mpc_median_ms": mpc.get("median_ms"),
        "mpc_p99_ms": mpc.get("p99_ms"),
    }
