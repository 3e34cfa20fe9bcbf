"""Random faults for campaigns: which vehicles fail, how and when, drawn from a seed.

A SPEC is a comma-separated list of ``KEY=VALUE``:

``comm=N``           communication faults (the modem falls silent for a while)
``recoverable=N``    recoverable vehicle faults (LOWCTRL stops for a while)
``unrecoverable=N``  unrecoverable vehicle faults (the vehicle stops for good and escapes)
``start=A:B``        samples at which faults may begin (default: 10 to samples - 35)
``comm_duration=A:B`` samples a communication fault lasts (default 3:12)
``duration=A:B``     samples a recoverable vehicle fault lasts (default 5:30)
``distinct=BOOL``    every fault on a different vehicle (default true)

for example ``comm=1,recoverable=1,unrecoverable=1``. Kinds still to come (sensor dropouts,
message-loss levels) are new keys with a count or a level; :func:`generate_faults` draws each kind
in its own block so that adding one does not change the draws of the others.

The result is the scenario's ``[faults]`` table (named ``r1``, ``r2`` ...), which replaces the
scenario's own faults for that case (:func:`uuvsim.campaign.cases.build_cases`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from uuvsim.errors import UserError


@dataclass(frozen=True)
class RandomFaultSpec:
    """How many faults of each kind to draw, and the ranges of their times."""

    comm: int = 0
    recoverable: int = 0
    unrecoverable: int = 0
    start: tuple[int, int] | None = None  #: inclusive; default (10, samples - 35)
    comm_duration: tuple[int, int] = (3, 12)
    duration: tuple[int, int] = (5, 30)
    distinct: bool = True

    @property
    def total(self) -> int:
        """Number of faults per case."""
        return self.comm + self.recoverable + self.unrecoverable


_EXPECTED = {
    "comm": "a count >= 0",
    "recoverable": "a count >= 0",
    "unrecoverable": "a count >= 0",
    "distinct": "true or false",
    "start": "A:B with 0 <= A <= B",
}


def parse_fault_spec(text: str) -> RandomFaultSpec:
    """Read a SPEC string (see the module docstring); errors name the key and what was expected."""
    known = {f.name: f for f in fields(RandomFaultSpec)}
    values: dict = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or key not in known:
            raise UserError(
                f"--random-faults: {item!r}: expected KEY=VALUE with KEY one of {', '.join(known)}"
            )
        raw = raw.strip()
        try:
            if key in ("comm", "recoverable", "unrecoverable"):
                values[key] = int(raw)
                if values[key] < 0:
                    raise ValueError
            elif key == "distinct":
                if raw.lower() not in ("true", "false"):
                    raise ValueError
                values[key] = raw.lower() == "true"
            else:
                lo, hi = (int(v) for v in raw.split(":"))
                if lo > hi or lo < (0 if key == "start" else 1):
                    raise ValueError
                values[key] = (lo, hi)
        except ValueError:
            expected = _EXPECTED.get(key, "A:B with 1 <= A <= B")
            raise UserError(f"--random-faults: {key}={raw}: expected {expected}") from None
    return RandomFaultSpec(**values)


def generate_faults(
    spec: RandomFaultSpec, vehicles: list[str], samples: int, seed: int
) -> dict[str, dict]:
    """Draw the faults of one case.

    Parameters
    ----------
    spec : RandomFaultSpec
        What to draw.
    vehicles : list of str
        The fleet's vehicle names.
    samples : int
        Length of the run (bounds the default start range).
    seed : int
        The case's seed: the same seed gives the same faults.

    Returns
    -------
    dict
        ``{"r1": {"kind", "vehicle", "start", "duration", "recoverable"}, ...}`` in the scenario's
        ``[faults]`` form, ordered by start.
    """
    if spec.distinct and spec.total > len(vehicles):
        raise UserError(
            f"--random-faults: {spec.total} faults on distinct vehicles, but the fleet has "
            f"{len(vehicles)}; use distinct=false"
        )
    first = min(10, samples - 1)  # the default range, for runs shorter than 10 samples too
    lo, hi = spec.start or (first, max(first, samples - 35))
    hi = min(hi, samples - 1)
    if lo > hi:
        raise UserError(
            f"--random-faults: start={lo}:{spec.start[1]}: expected a range that begins within "
            f"the run's {samples} samples"
        )
    rng = np.random.default_rng([seed, 7])  # 7: this module's stream, apart from other seeded draws
    order = rng.permutation(len(vehicles)) if spec.distinct else None
    drawn = []
    kinds = (
        ("communication", spec.comm, spec.comm_duration, True),
        ("vehicle", spec.recoverable, spec.duration, True),
        ("vehicle", spec.unrecoverable, None, False),
    )
    for block, (kind, count, durations, recoverable) in enumerate(kinds):
        sub = np.random.default_rng([seed, 7, block])
        for _ in range(count):
            if order is not None:
                vehicle = vehicles[int(order[len(drawn)])]
            else:
                vehicle = vehicles[int(sub.integers(len(vehicles)))]
            fault = {
                "kind": kind,
                "vehicle": vehicle,
                "start": int(sub.integers(lo, hi + 1)),
                "recoverable": recoverable,
            }
            if durations is not None:
                fault["duration"] = int(sub.integers(durations[0], durations[1] + 1))
            drawn.append(fault)
    drawn.sort(key=lambda f: (f["start"], f["vehicle"]))
    return {f"r{i + 1}": fault for i, fault in enumerate(drawn)}
