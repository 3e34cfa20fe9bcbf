"""``uuvsim bench``: how fast the ND-MPC, the paper scenario, MuJoCo and large fleets run.

(a) The ND-MPC: the problems met in a closed-loop run of the paper scenario are recorded, then the
    same set is solved by the project's fast solver and by a plain CasADi-IPOPT baseline, each
    solve timed around the call; medians, p99, their ratio and the largest relative difference in
    optimal cost (over the problems both solved).
(b) The kinematic paper scenario: wall time of whole runs (median).
(c) The MuJoCo fleet: raw ``mj_step`` rate against the full stack, when the MuJoCo plant exists.
(d) Scaling: wedge fleets of several sizes, cost per agent-sample and in total.
(e) The dm_control environment (``uuvsim.envs``) at ``"lowctrl"``: LOWCTRL ticks per second with
    one vehicle driven from outside, against the plant's compiled flight of the same fleet.

Every figure is a median of repeats: the machine is shared and noisy.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from controllers.ndmpc import NdmpcProblem, NdmpcSettings

#: IPOPT relaxes every bound by 1e-8 by default; the problems' L1 slacks (weight 1e3) turn that
#: into a cost 4e-5 below the true optimum, a relative error above 1e-4 on the small costs of a
#: settled formation. The baseline honours the bounds exactly, as the SQP backend does.
EXACT_BOUNDS = {"ipopt.bound_relax_factor": 0.0}
#: Largest difference of two plans' controls (normalised units) still taken as one minimiser.
SAME_MINIMISER = 1e-3


@dataclass
class RecordedProblem:
    """One ND-MPC problem as an agent posed it: the settings and the arguments of ``solve``.

    ``arguments`` holds ``situation`` (a :class:`~controllers.ndmpc.Situation`), ``warm_start``
    and ``multipliers``, copied.
    """

    settings: NdmpcSettings
    arguments: dict
    evasive: bool = False  #: posed to the evasive variant of the problem


@dataclass
class BenchConfig:
    """What the bench runs; the defaults are the full figures, a test uses a tiny one."""

    scenario: str = "paper_sect5"
    fast_solver: str = "sqp"
    baseline_solver: str = "ipopt"
    mpc_repeats: int = 3
    paper_runs: int = 3
    paper_samples: int | None = None
    scaling_sizes: tuple[int, ...] = (5, 10, 20, 50)
    scaling_samples: int = 40
    scaling_runs: int = 3
    scaling_pattern: str = "wedge"
    mujoco_scenario: str = "paper_sect5_mujoco"
    mujoco_samples: int | None = None  # None: the whole mission, faults and surfacing included
    mujoco_runs: int = 3
    env_samples: int = 10  # formation samples of each environment episode and flight
    env_runs: int = 3
    overrides: list[str] = field(default_factory=list)


@contextlib.contextmanager
def recording_problems():
    """Record every :meth:`NdmpcProblem.solve` call made inside the block.

    Yields the list that fills up with :class:`RecordedProblem`. The arguments are copied, so
    later changes by the caller do not alter the record.
    """
    problems: list[RecordedProblem] = []
    original = NdmpcProblem.solve

    def solve(self, situation, warm_start=None, multipliers=None):
        copied = dataclasses.replace(
            situation,
            **{
                f.name: _copied(getattr(situation, f.name))
                for f in dataclasses.fields(situation)
                if f.name != "r_k"
            },
        )
        args = {"situation": copied, "warm_start": _copied(warm_start)}
        args["multipliers"] = _copied(multipliers)
        problems.append(RecordedProblem(self.settings, args, self.evasive))
        return original(self, situation, warm_start, multipliers)

    NdmpcProblem.solve = solve
    try:
        yield problems
    finally:
        NdmpcProblem.solve = original


def _copied(value):
    """A deep copy of an argument of ``solve``: None, an array, or a tuple of arrays."""
    if value is None:
        return None
    if isinstance(value, tuple):
        return tuple(np.array(v, copy=True) for v in value)
    return np.array(value, copy=True)


def _scenario(config: BenchConfig, extra: list[str] = ()):
    from uuvsim.scenario import load_scenario, scenario_path

    overrides = list(config.overrides) + list(extra)
    if config.paper_samples is not None:
        overrides.append(f"mission.samples={config.paper_samples}")
    return load_scenario(scenario_path(config.scenario), overrides)


def record_paper_problems(config: BenchConfig) -> list[RecordedProblem]:
    """The ND-MPC problems of one closed-loop run of the scenario (with its own solver)."""
    from uuvsim.simulation import Simulation

    scenario = _scenario(config)
    with recording_problems() as problems:
        Simulation(scenario).run()
    return problems


def compare_solvers(
    problems: list[RecordedProblem], fast: str, baseline: str, repeats: int = 1
) -> dict:
    """Solve ``problems`` with two backends, interleaved so both see the same machine load.

    Returns
    -------
    dict
        ``median_ms``, ``p99_ms`` (fast), ``baseline_median_ms``, ``baseline_p99_ms``,
        ``speedup`` (ratio of medians), ``max_cost_rel_diff`` (over problems both solved to the
        same minimiser: plans within ``SAME_MINIMISER``), ``max_cost_rel_diff_all`` (over all
        problems both solved), ``different_minima`` (both solved, different minimisers) and
        ``different_minima_fast_lower`` (of those, where the fast solver's cost is lower),
        ``problems``, ``fast_failures``, ``baseline_failures``, ``fast_rescued`` (solved by the
        fast backend's IPOPT rescue).
    """
    built: dict[tuple, NdmpcProblem] = {}

    def problem(settings: NdmpcSettings, solver: str, evasive: bool) -> NdmpcProblem:
        key = (settings, solver, evasive)
        if key not in built:
            built[key] = NdmpcProblem(
                dataclasses.replace(settings, solver=solver),
                ipopt_options=EXACT_BOUNDS,
                evasive=evasive,
            )
        return built[key]

    times = {fast: [], baseline: []}
    results = {fast: [], baseline: []}
    for rec in problems:
        for solver in (fast, baseline):
            mpc = problem(rec.settings, solver, rec.evasive)
            best = np.inf
            for _ in range(max(repeats, 1)):
                t0 = time.perf_counter()
                sol = mpc.solve(**rec.arguments)
                best = min(best, time.perf_counter() - t0)
            # the best of a few repeats: what the solver costs, not what the neighbours took
            times[solver].append(1e3 * best)
            results[solver].append(sol)
    fast_ms, base_ms = np.array(times[fast]), np.array(times[baseline])
    same, other = [], []  # relative cost differences at the same minimiser and at different ones
    fast_lower = 0
    for a, b in zip(results[fast], results[baseline], strict=True):
        if not (a.success and b.success):
            continue
        rel = abs(a.cost - b.cost) / max(abs(b.cost), 1e-12)
        # the problems are not convex: two solvers may stop at different local minima, which
        # says nothing about their accuracy; those are counted apart
        if np.max(np.abs(a.plan - b.plan)) <= SAME_MINIMISER:
            same.append(rel)
        else:
            other.append(rel)
            fast_lower += a.cost < b.cost
    median, base_median = _median(fast_ms), _median(base_ms)
    return {
        "median_ms": median,
        "p99_ms": _percentile(fast_ms, 99),
        "baseline_median_ms": base_median,
        "baseline_p99_ms": _percentile(base_ms, 99),
        "speedup": base_median / median if median else None,
        "max_cost_rel_diff": float(max(same)) if same else None,
        "max_cost_rel_diff_all": float(max(same + other)) if same or other else None,
        "different_minima": len(other),
        "different_minima_fast_lower": int(fast_lower),
        "problems": len(problems),
        "fast_failures": sum(not s.success for s in results[fast]),
        "baseline_failures": sum(not s.success for s in results[baseline]),
        "fast_rescued": sum("rescue" in s.status or "rejected" in s.status for s in results[fast]),
    }


def _median(values) -> float | None:
    return float(np.median(values)) if len(values) else None


def _percentile(values, q) -> float | None:
    return float(np.percentile(values, q)) if len(values) else None


def bench_mpc(config: BenchConfig) -> dict:
    """(a): record the paper run's problems, then compare the fast solver with the baseline."""
    problems = record_paper_problems(config)
    return compare_solvers(problems, config.fast_solver, config.baseline_solver, config.mpc_repeats)


def bench_paper(config: BenchConfig) -> dict:
    """(b): median wall time of whole kinematic runs of the scenario with the fast solver."""
    from uuvsim.simulation import Simulation

    scenario = _scenario(config, [f"mpc.solver={config.fast_solver!r}".replace("'", '"')])
    walls = []
    for _ in range(max(config.paper_runs, 1)):
        t0 = time.perf_counter()
        Simulation(scenario).run()
        walls.append(time.perf_counter() - t0)
    return {"median_s": float(np.median(walls)), "runs": walls}


def bench_mujoco(config: BenchConfig) -> tuple[dict | None, str]:
    """(c): raw ``mj_step`` rate of the fleet model against the full stack.

    The full stack is a run of the MuJoCo scenario (hydrodynamics, LOWCTRL, sensors, LOC, the
    ND-MPC, the LAN), the whole mission unless ``mujoco_samples`` says otherwise; its rate is
    physics steps per wall second, set-up excluded. The raw rate is ``mj_step`` alone, called
    from C (``nstep``) as the full stack calls it, on a copy of the same compiled model from the
    same initial state, with gravity off: without buoyancy the gliders would otherwise sink to
    the seabed and its contacts, which the mission never has, would slow the raw steps.
    Full and raw runs alternate ``mujoco_runs`` times; the rates are medians and the ratio is
    theirs. Returns ``(None, reason)`` if MuJoCo cannot run.
    """
    try:
        import mujoco

        from uuvsim.simulation import Simulation
    except ImportError as err:
        return None, f"MuJoCo is not available: {err}"
    extra = [] if config.mujoco_samples is None else [f"mission.samples={config.mujoco_samples}"]
    scenario = _scenario(
        dataclasses.replace(config, scenario=config.mujoco_scenario, paper_samples=None), extra
    )
    raw_rates, full_rates = [], []
    for _ in range(max(config.mujoco_runs, 1)):
        sim = Simulation(scenario)
        plant = sim.plant
        qpos, qvel = plant.data.qpos.copy(), plant.data.qvel.copy()
        t0 = time.perf_counter()
        sim.run()
        full_wall = time.perf_counter() - t0
        steps = int(round(plant.data.time / plant.model.opt.timestep))
        model = copy.copy(plant.model)
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_GRAVITY
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(model, data)
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=steps)
        raw_wall = time.perf_counter() - t0
        raw_rates.append(steps / raw_wall)
        full_rates.append(steps / full_wall)
    raw, full = float(np.median(raw_rates)), float(np.median(full_rates))
    return {
        "raw_steps_per_s": raw,
        "full_steps_per_s": full,
        "ratio": full / raw,
        "runs_raw_steps_per_s": raw_rates,
        "runs_full_steps_per_s": full_rates,
        "steps": steps,
        "raw_contacts": int(data.ncon),
        "vehicles": len(plant.names),
        "scenario": config.mujoco_scenario,
    }, ""


def bench_scaling(config: BenchConfig) -> list[dict]:
    """(d): fleets from a pattern, the fast solver; cost per agent-sample and total wall time.

    Both are of the run, set-up (building the agents and their solvers) excluded; ``setup_s``
    gives it. Each size is run ``scaling_runs`` times, the sizes taken in turn so that a change
    in the machine's load falls on all of them, and the medians are reported (the runs too).
    A smaller fleet's run is shorter, so a burst of load on a shared machine weighs more in it:
    each size is repeated, within its turn, until it has run about as many agent-samples as
    the largest (a 5-vehicle fleet ten times for one run of 50).
    """
    from uuvsim.patterns import pattern_scenario_data
    from uuvsim.scenario import scenario_from_dict
    from uuvsim.simulation import Simulation

    runs = {n: [] for n in config.scaling_sizes}
    largest = max(config.scaling_sizes)
    repeats = {n: max(int(round(largest / n)), 1) for n in config.scaling_sizes}
    # within a turn the repeats go round the sizes, so that a burst of load is shared
    turn = [
        size
        for r in range(max(repeats.values()))
        for size in config.scaling_sizes
        if r < repeats[size]
    ]
    for _ in range(max(config.scaling_runs, 1)):
        for n in turn:
            data = pattern_scenario_data(
                n, config.scaling_pattern, samples=config.scaling_samples, solver=config.fast_solver
            )
            scenario = scenario_from_dict(data, f"<bench scaling n={n}>")
            t0 = time.perf_counter()
            sim = Simulation(scenario)  # builds (and on a new machine compiles) the solvers
            setup = time.perf_counter() - t0
            t0 = time.perf_counter()
            result = sim.run()
            runs[n].append((time.perf_counter() - t0, setup, result.record.samples))
    rows = []
    for n, measured in runs.items():
        total, setup, samples = (np.array(v) for v in zip(*measured, strict=True))
        per_agent = 1e3 * total / (n * samples)
        rows.append(
            {
                "n": n,
                "per_agent_ms": float(np.median(per_agent)),
                "total_s": float(np.median(total)),
                "setup_s": float(np.median(setup)),
                "samples": int(samples[0]),
                "runs_per_agent_ms": per_agent.tolist(),
            }
        )
    return rows


def bench_env(config: BenchConfig) -> dict:
    """(e): the ``lowctrl`` environment's ticks per second against the compiled flight.

    The flight is ``Simulation.run`` of the MuJoCo scenario (every LOWCTRL sample of a formation
    sample in one compiled call); the environment flies the same mission with its first vehicle
    driven from outside, one step per tick, its actions LOWCTRL's own advice (the same flight),
    observations and rewards computed at every step. Set-up and reset are excluded. The two
    alternate ``env_runs`` times; rates are medians, the ratio is theirs.
    """
    from uuvsim import envs
    from uuvsim.simulation import Simulation

    extra = [f"mission.samples={config.env_samples}"]
    scenario = _scenario(
        dataclasses.replace(config, scenario=config.mujoco_scenario, paper_samples=None), extra
    )
    first = scenario.vehicle_names[0]
    env = envs.make(scenario, control="lowctrl", vehicles=[first])
    flight, stepped = [], []
    for _ in range(max(config.env_runs, 1)):
        sim = Simulation(scenario, problems=env.physics.mission.sim.problems)
        t0 = time.perf_counter()
        sim.run()
        flight.append(config.env_samples * sim.ticks / (time.perf_counter() - t0))
        step = env.reset()
        ticks, t0 = 0, time.perf_counter()
        while not step.last():
            step = env.step({first: step.observation[f"{first}/lowctrl_advice"]})
            ticks += 1
        stepped.append(ticks / (time.perf_counter() - t0))
    env.close()
    rate, compiled = float(np.median(stepped)), float(np.median(flight))
    return {
        "env_ticks_per_s": rate,
        "flight_ticks_per_s": compiled,
        "ratio": rate / compiled,
        "runs_env_ticks_per_s": stepped,
        "runs_flight_ticks_per_s": flight,
        "ticks": ticks,
        "vehicles": len(scenario.vehicles),
        "scenario": config.mujoco_scenario,
    }


def run_bench(config: BenchConfig | None = None) -> dict:
    """All five measurements as one JSON-ready dict (see the module docstring)."""
    config = config or BenchConfig()
    mpc = bench_mpc(config)
    paper = bench_paper(config)
    mujoco, reason = bench_mujoco(config)
    scaling = bench_scaling(config)
    env = bench_env(config)
    return {
        "env": env,
        "mpc": mpc,
        "paper_kinematic_s": paper["median_s"],
        "paper_kinematic_runs_s": paper["runs"],
        "mujoco": mujoco,
        "mujoco_reason": reason if mujoco is None else None,
        "scaling": scaling,
        "config": dataclasses.asdict(config),
    }


def format_table(report: dict) -> str:
    """The bench report as a readable table."""
    m = report["mpc"]

    def f(v, spec=".3f"):
        return "-" if v is None else format(v, spec)

    lines = [
        f"ND-MPC on the paper's problems ({m['problems']} recorded; fast solver vs CasADi-IPOPT)",
        f"  median      {f(m['median_ms'])} ms   vs {f(m['baseline_median_ms'])} ms",
        f"  p99         {f(m['p99_ms'])} ms   vs {f(m['baseline_p99_ms'])} ms",
        f"  speedup     {f(m['speedup'], '.1f')}x (medians)",
        f"  cost diff   {f(m['max_cost_rel_diff'], '.1e')} (largest relative, same minimiser)",
        f"  minima      {m['different_minima']} problems solved to different local minima "
        f"(fast lower in {m['different_minima_fast_lower']}; largest cost difference "
        f"{f(m['max_cost_rel_diff_all'], '.2f')})",
        f"  failures    {m['fast_failures']} vs {m['baseline_failures']}; "
        f"{m['fast_rescued']} solved by the IPOPT rescue",
        f"Kinematic paper scenario: {f(report['paper_kinematic_s'])} s (median wall)",
    ]
    mj = report["mujoco"]
    if mj is None:
        lines.append(f"MuJoCo fleet: not measured ({report['mujoco_reason']})")
    else:
        lines.append(
            f"MuJoCo fleet: raw {mj['raw_steps_per_s']:.0f} steps/s, full stack "
            f"{mj['full_steps_per_s']:.0f} steps/s (ratio {mj['ratio']:.2f})"
        )
    e = report["env"]
    lines.append(
        f"dm_control environment (lowctrl, one vehicle driven): {e['env_ticks_per_s']:.0f} "
        f"ticks/s vs the compiled flight {e['flight_ticks_per_s']:.0f} (ratio {e['ratio']:.3f})"
    )
    lines.append("Scaling        n   per agent-sample [ms]   total [s]")
    for row in report["scaling"]:
        lines.append(
            f"           {row['n']:5d}   {row['per_agent_ms']:21.3f}   {row['total_s']:9.2f}"
        )
    return "\n".join(lines)
