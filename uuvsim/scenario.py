"""Scenarios: TOML files validated on load into typed settings.

A scenario names the fleet, the formation shape, the mission of the virtual vehicle V0, the
ND-MPC settings (the paper's Table 1), the LAN, the faults and the plant. Numbers may be written
as expressions of ``pi`` (``"pi/3"``, ``"2*pi/9"``), as in the paper.

Every problem is reported as a :class:`~uuvsim.errors.ScenarioError` naming the file, the dotted
field and what was expected.

Examples
--------
>>> sc = load_scenario(scenario_path("paper_sect5"), overrides=["faults.f1.enabled=false"])
>>> sc.faults["f1"].enabled
False
"""

from __future__ import annotations

import ast
import math
import operator
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)

from uuvsim.errors import ScenarioError, UserError
from uuvsim.formation import FormationTree, Slot
from uuvsim.resources import data_dir

DEFAULT_SCENARIO = "paper_sect5"

_OPS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
    ast.USub: operator.neg,
    ast.UAdd: operator.pos,
}


def _evaluate(node: ast.AST) -> float:
    if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id == "pi":
        return math.pi
    if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_evaluate(node.left), _evaluate(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_evaluate(node.operand))
    raise ValueError


def parse_number(value: Any) -> Any:
    """Turn ``"2*pi/9"`` and the like into a float; leave other values to the type check."""
    if isinstance(value, str):
        try:
            return _evaluate(ast.parse(value, mode="eval").body)
        except (SyntaxError, ValueError, ZeroDivisionError):
            raise ValueError(
                f"expected a number or an expression of pi such as 'pi/3', got {value!r}"
            ) from None
    if isinstance(value, bool):
        raise ValueError(f"expected a number, got {value!r}")
    return value


def _finite(value: float) -> float:
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number, got {value!r}")
    return value


Number = Annotated[float, BeforeValidator(parse_number)]
Pose = Annotated[tuple[Number, Number, Number], Field(description="x, y, theta")]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class V0Path(_Section):
    """The virtual vehicle V0: a unicycle whose path the main leader tracks."""

    start: Pose
    speed: Number = Field(gt=0, description="normalised surge per sample")
    path: Literal["s_curve", "line"] = "s_curve"
    amplitude: Number = Field(0.0, description="heading swing of the S, rad")
    period: int = Field(121, gt=0, description="samples for one full S")


class Mission(_Section):
    """Length of the run and the conversion of formation units to SI."""

    samples: int = Field(gt=0)
    sample_time: Number = Field(1.0, gt=0, description="Ts, seconds per sample")
    length_unit: Number = Field(1.0, gt=0, description="metres per formation unit")
    v0: V0Path


class SlotSpec(_Section):
    """A slot of the formation tree."""

    id: int = Field(gt=0)
    parent: int = Field(ge=0, description="parent slot; 0 is the virtual vehicle V0")
    offset: tuple[Number, Number] | tuple[Number, Number, Number]


class Formation(_Section):
    """The formation shape."""

    tolerance: Number = Field(0.1, gt=0, description="settling tolerance, formation units")
    slots: list[SlotSpec] = Field(min_length=1)

    def tree(self) -> FormationTree:
        """The slots as a :class:`~uuvsim.formation.FormationTree`."""
        return FormationTree(
            Slot(s.id, s.parent, tuple(s.offset) + (0.0,) * (3 - len(s.offset))) for s in self.slots
        )


class Vehicle(_Section):
    """One vehicle of the fleet; its position in the list is its sequence number."""

    name: str = Field(min_length=1)
    initial: Pose
    slot: int | None = Field(None, gt=0, description="initial slot; default: its sequence number")
    model: str = "slocum"


class MPC(_Section):
    """FORMCTRL's ND-MPC settings: the paper's Table 1 and the solver."""

    horizon: int = Field(gt=0, description="p, prediction horizon in samples")
    v_min: Number
    v_max: Number
    s_min: Number = 0.0
    s_max: Number = 0.0
    w_max: Number = Field(gt=0)
    dv_max: Number = Field(gt=0)
    ds_max: Number = Field(0.0, ge=0)
    dw_max: Number = Field(gt=0)
    rho_x: Number = Field(ge=0)
    rho_y: Number = Field(ge=0)
    rho_theta: Number = Field(ge=0)
    mu: Number = Field(ge=0)
    sigma: Number = Field(ge=0)
    eta: Number = Field(ge=0)
    collision_distance: Number = Field(gt=0, description="d, minimum separation")
    stability: Literal["soft", "hard", "off"] = "soft"
    stability_penalty: Number = Field(1e3, gt=0)
    neighbours: int = Field(4, ge=0, description="nearest vehicles in the collision constraint")
    solver: Literal["ipopt"] = "ipopt"
    max_iter: int = Field(100, gt=0)

    @model_validator(mode="after")
    def _limits_ordered(self):
        if self.v_min > self.v_max:
            raise ValueError(f"expected v_min <= v_max, got {self.v_min} > {self.v_max}")
        if self.s_min > self.s_max:
            raise ValueError(f"expected s_min <= s_max, got {self.s_min} > {self.s_max}")
        return self

    @property
    def max_speed(self) -> float:
        """max(|v_min|, |s_min|, |v_max|, |s_max|), as in the collision constraint (22)."""
        return max(abs(self.v_min), abs(self.s_min), abs(self.v_max), abs(self.s_max))


class LAN(_Section):
    """LANCOM: the acoustic local network between agents."""

    delay_samples: int = Field(1, ge=1, description="tau: samples from send to delivery")
    bytes_per_float: int = Field(4, gt=0)


class Fault(_Section):
    """A fault injected into one vehicle."""

    kind: Literal["communication", "vehicle"]
    vehicle: str
    start: int = Field(ge=0, description="first sample in fault")
    duration: int | None = Field(None, gt=0, description="samples; omit for the rest of the run")
    recoverable: bool = True
    enabled: bool = True


class Escape(_Section):
    """ESCAPE: how an unrecoverably faulty vehicle leaves the formation."""

    clear_distance: Number = Field(3.0, gt=0, description="formation units from every vehicle")
    speed: Number | None = Field(None, gt=0, description="normalised; default mpc.v_max")


class Plant(_Section):
    """Which plant the fleet flies in."""

    kind: Literal["kinematic"] = "kinematic"


class Scenario(_Section):
    """A whole scenario, validated."""

    name: str
    description: str = ""
    seed: int = 0
    mission: Mission
    formation: Formation
    vehicles: list[Vehicle] = Field(min_length=1)
    mpc: MPC
    lan: LAN = LAN()
    faults: dict[str, Fault] = {}
    escape: Escape = Escape()
    plant: Plant = Plant()
    source: str = Field("<memory>", exclude=True)

    @model_validator(mode="after")
    def _consistent(self):
        try:
            self.formation.tree()
        except ValueError as err:
            raise _FieldError(("formation", "slots"), f"expected a rooted tree: {err}") from None
        slot_ids = {s.id for s in self.formation.slots}
        if len(slot_ids) != len(self.formation.slots):
            raise _FieldError(("formation", "slots"), "expected unique slot ids")
        names = [v.name for v in self.vehicles]
        if len(set(names)) != len(names):
            raise _FieldError(("vehicles",), f"expected unique vehicle names, got {names}")
        used = set()
        for i, v in enumerate(self.vehicles):
            slot = v.slot if v.slot is not None else i + 1
            if slot not in slot_ids:
                raise _FieldError(("vehicles", i, "slot"), f"expected one of the slots, got {slot}")
            if slot in used:
                raise _FieldError(("vehicles", i, "slot"), f"slot {slot} is already taken")
            used.add(slot)
        for fname, fault in self.faults.items():
            if fault.vehicle not in names:
                raise _FieldError(
                    ("faults", fname, "vehicle"),
                    f"expected one of {names}, got unknown vehicle {fault.vehicle!r}",
                )
        return self

    @property
    def vehicle_names(self) -> list[str]:
        """Vehicle names in sequence order."""
        return [v.name for v in self.vehicles]

    def vehicle_index(self, name: str) -> int:
        """1-based sequence number of the vehicle called ``name``."""
        return self.vehicle_names.index(name) + 1

    def initial_assignment(self) -> dict[int, int | None]:
        """Slot -> vehicle index at the start (None for empty slots)."""
        out: dict[int, int | None] = {s.id: None for s in self.formation.slots}
        for i, v in enumerate(self.vehicles):
            out[v.slot if v.slot is not None else i + 1] = i + 1
        return out


class _FieldError(ValueError):
    """A cross-field error that knows its location in the file."""

    def __init__(self, loc: tuple, message: str):
        super().__init__(message)
        self.loc = loc
        self.message = message


def _dotted(loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _describe(error: dict) -> tuple[str, str]:
    """(field, expected) from one pydantic error."""
    loc = tuple(p for p in error["loc"] if not str(p).startswith("function-"))
    # pydantic lists the variants of a union in the location; they add nothing for a reader
    loc = tuple(p for p in loc if not (isinstance(p, str) and p.startswith("tuple[")))
    kind = error["type"]
    if kind == "missing":
        return _dotted(loc), "required field is missing"
    if kind == "extra_forbidden":
        return _dotted(loc), "unknown field"
    ctx_err = (error.get("ctx") or {}).get("error")
    if isinstance(ctx_err, _FieldError):
        return _dotted(ctx_err.loc), ctx_err.message
    msg = error["msg"].removeprefix("Value error, ")
    got = error.get("input")
    if kind not in ("value_error",) and not isinstance(got, dict | list):
        msg += f", got {got!r}"
    return _dotted(loc), msg


def _set_dotted(data: dict, key: str, value: Any, source: str) -> None:
    parts = key.split(".")
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ScenarioError(source, ".".join(parts[: depth + 1]), "no such list index")
            node = node[int(part)]
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            raise ScenarioError(source, ".".join(parts[: depth + 1]), "is not a table")
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise ScenarioError(source, key, "no such list index")
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ScenarioError(source, key, "is not a table")


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``KEY=VALUE``; VALUE is read as a TOML value, or kept as a string."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ScenarioError("--set", text, "expected KEY=VALUE with a dotted KEY")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return key.strip(), value


def scenario_from_dict(data: dict, source: str = "<memory>") -> Scenario:
    """Validate a scenario given as a dict (as read from TOML)."""
    try:
        return Scenario.model_validate({**data, "source": source})
    except ValidationError as err:
        field, expected = _describe(err.errors()[0])
        raise ScenarioError(source, field, expected) from None


def scenario_path(name_or_path: str | Path | None) -> Path:
    """Resolve a scenario argument: a file path, or the name of one in ``scenarios/``."""
    if name_or_path is None:
        name_or_path = DEFAULT_SCENARIO
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        path = data_dir("scenarios") / f"{name_or_path}.toml"
    return path


def load_scenario(path: str | Path, overrides: list[str] = ()) -> Scenario:
    """Read, override and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    overrides : list of str
        ``KEY=VALUE`` strings applied by dotted path before validation, as ``--set`` does.

    Raises
    ------
    ScenarioError
        If the file is not valid TOML or does not validate; the message names the file and field.
    """
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{source}: scenario file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise UserError(f"{source}: cannot read the scenario file: {err}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(source, "", f"expected valid TOML: {err}") from None
    for item in overrides:
        key, value = parse_override(item)
        _set_dotted(data, key, value, f"{source} (--set {item})")
    suffix = f" (with --set {' '.join(overrides)})" if overrides else ""
    return scenario_from_dict(data, source + suffix)
