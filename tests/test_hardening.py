"""Hardened inputs: scenario errors, a NaN in the loop and Ctrl-C end cleanly.

- a property-based test (hypothesis) mutates the paper scenario and checks that ``uuvsim run``
  either runs it or ends with exit code 2 and one line naming the file and the field;
- a NaN in the plant or a controller stops the run with one line, exit code 2 and a valid partial
  log;
- SIGINT during a run leaves a valid partial log and exit code 130.
"""

import contextlib
import io
import json
import math
import os
import re
import select
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from uuvsim.cli import main
from uuvsim.errors import EXIT_FORMATION_FAILED
from uuvsim.scenario import Scenario, scenario_path

PAPER = scenario_path("paper_sect5")
PAPER_TEXT = PAPER.read_text(encoding="utf-8")
#: the paper scenario shortened to 2 samples, so that a mutation that still validates runs fast
BASE_TEXT = re.sub(r"(?m)^samples = 121", "samples = 2", PAPER_TEXT)
BASE = tomllib.loads(BASE_TEXT)
assert BASE["mission"]["samples"] == 2
#: top-level scenario fields: every error must name a field under one of them
TOP_FIELDS = set(Scenario.model_fields) - {"source"}
ERROR = re.compile(r"^uuvsim run: error: (?P<rest>.*)$")
CATEGORY = {bool: "bool", int: "number", float: "number", str: "str", list: "list", dict: "dict"}


# --- a small TOML writer: every top-level key as one line with inline tables and arrays ----------


def toml_value(v) -> str:
    """``v`` as a TOML inline value."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_dumps(data: dict) -> str:
    """A whole document; tomllib reads back exactly ``data``."""
    return "".join(f"{json.dumps(k)} = {toml_value(v)}\n" for k, v in data.items())


# --- where to mutate -----------------------------------------------------------------------------


def walk(node, path=()):
    """Every (path, value) below ``node``, containers included."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        yield path + (key,), value
        if isinstance(value, dict | list):
            yield from walk(value, path + (key,))


PATHS = list(walk(BASE))
SCALARS = [p for p, v in PATHS if not isinstance(v, dict | list)]
TABLES = [()] + [p for p, v in PATHS if isinstance(v, dict)]


def dotted(path) -> str:
    """A path as the error messages write it: ``vehicles[0].initial[2]``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + part
    return out


def get(data, path):
    for part in path:
        data = data[part]
    return data


def mutated(path, op, value=None) -> dict:
    """A deep copy of BASE with ``op`` ("set", "delete", "add") applied at ``path``."""
    data = json.loads(json.dumps(BASE))
    parent = get(data, path[:-1]) if op != "add" else get(data, path)
    if op == "set":
        parent[path[-1]] = value
    elif op == "delete":
        del parent[path[-1]]
    else:
        parent["zz_unknown"] = value
    return data


# small: a mutation that still validates runs, and mission.samples may be one of them
small_numbers = st.one_of(st.integers(-3, 3), st.floats(-5, 5), st.sampled_from([0.0, -1.0]))
non_finite = st.sampled_from([math.nan, math.inf, -math.inf])
#: strings that are neither numbers, pi expressions nor booleans ("f", "no", "on", ... are)
words = st.text(alphabet="abcdeghjkl", min_size=1, max_size=4)
any_value = st.one_of(
    small_numbers,
    st.booleans(),
    words,
    st.lists(small_numbers, max_size=3),
    st.dictionaries(words, small_numbers, max_size=2),
)


def of_another_category(old):
    """Values that cannot be read as ``old``'s type (a word for a number, a list for a name)."""
    return any_value.filter(lambda v: CATEGORY[type(v)] != CATEGORY[type(old)])


@st.composite
def scenario_mutations(draw):
    """(file bytes, the field an error must name, or None when any field will do)."""
    op = draw(
        st.sampled_from(["wrong_type", "non_finite", "bad_value", "delete", "unknown", "garbage"])
    )
    if op == "wrong_type":
        path = draw(st.sampled_from(SCALARS))
        value = draw(of_another_category(get(BASE, path)))
        return toml_dumps(mutated(path, "set", value)).encode(), dotted(path)
    if op == "non_finite":
        path = draw(st.sampled_from(SCALARS))
        return toml_dumps(mutated(path, "set", draw(non_finite))).encode(), dotted(path)
    if op == "bad_value":  # the right type, any value: out of range, inconsistent or just fine
        path = draw(st.sampled_from(SCALARS))
        value = draw(small_numbers if isinstance(get(BASE, path), int | float) else any_value)
        return toml_dumps(mutated(path, "set", value)).encode(), None
    if op == "delete":  # required fields, optional ones, whole tables, vehicles, slots
        path = draw(st.sampled_from([p for p, _ in PATHS]))
        return toml_dumps(mutated(path, "delete")).encode(), None
    if op == "unknown":
        table = draw(st.sampled_from(TABLES))
        data = mutated(table, "add", draw(any_value))
        return toml_dumps(data).encode(), dotted(table + ("zz_unknown",))
    # garbage: the real file cut short or with random text spliced in, random text, random bytes
    kind = draw(st.sampled_from(["cut", "splice", "text", "bytes"]))
    if kind == "bytes":
        return draw(st.binary(max_size=60)), None
    if kind == "text":
        text = draw(st.text(st.characters(exclude_categories=("Cs",)), max_size=60))
        return text.encode(), None
    at = draw(st.integers(0, len(BASE_TEXT)))
    if kind == "cut":
        text = BASE_TEXT[:at]
    else:
        text = BASE_TEXT[:at] + draw(st.text("[]{}=\"'#,.\n abc0123", min_size=1)) + BASE_TEXT[at:]
    return text.encode(), None


def run_cli(argv) -> tuple[int, str]:
    """``uuvsim`` in-process: exit code and stderr; any exception escapes (a traceback)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, err.getvalue()


@settings(
    max_examples=40,
    deadline=None,
    derandomize=True,  # the same examples in every CI run
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(scenario_mutations())
# found by this test: a negative seed and NaN/inf values used to pass validation and crash the run
@example((toml_dumps(mutated(("seed",), "set", -1)).encode(), "seed"))
@example(
    (
        toml_dumps(mutated(("vehicles", 0, "initial", 1), "set", math.nan)).encode(),
        "vehicles[0].initial[1]",
    )
)
@example((toml_dumps(mutated(("mpc", "v_max"), "set", math.inf)).encode(), "mpc.v_max"))
def test_any_scenario_mutation_runs_or_fails_with_one_line(mutation):
    content, field = mutation
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mutant.toml"
        path.write_bytes(content)
        out = Path(tmp) / "out"
        code, stderr = run_cli(["run", str(path), "--quiet", "--no-plot", "--out", str(out)])
        try:
            tomllib.loads(content.decode("utf-8"))
            toml_ok = True
        except (UnicodeDecodeError, tomllib.TOMLDecodeError):
            toml_ok = False
        if code in (0, EXIT_FORMATION_FAILED):  # it ran (two samples are too few to form)
            assert toml_ok and field is None
            assert json.loads((out / "metrics.json").read_text())["samples"] <= 5
            return
        assert code == 2, stderr
        assert not out.exists()  # an invalid scenario writes nothing
        lines = stderr.splitlines()
        assert len(lines) == 1, stderr
        match = ERROR.match(lines[0])
        assert match, lines[0]
        rest = match["rest"]
        assert rest.startswith(f"{path}: "), rest
        rest = rest.removeprefix(f"{path}: ")
        if not toml_ok:
            assert rest.startswith(("expected valid TOML", "cannot read")), rest
            return
        reported = rest.split(": ", 1)[0]
        if field is not None:  # the mutated field itself
            assert reported == field or reported.startswith(field + "."), (field, rest)
        else:  # some field of the schema (a cross-field check may name another one)
            assert re.split(r"[.\[]", reported)[0] in TOP_FIELDS, rest


@pytest.mark.parametrize("scenario", ["paper_sect5_mujoco", "paper_sect5"])
def test_unknown_vehicle_model_names_the_file_and_the_field(tmp_path, scenario):
    # on the kinematic plant as well, which has no use for the model
    text = scenario_path(scenario).read_text()
    path = tmp_path / "glider.toml"
    path.write_text(text.replace('name = "V2"', 'name = "V2"\nmodel = "seaglider"', 1))
    out = tmp_path / "out"
    code, stderr = run_cli(["run", str(path), "--quiet", "--no-plot", "--out", str(out)])
    assert code == 2 and len(stderr.splitlines()) == 1, stderr
    assert f"{path}: vehicles[1].model: one of slocum, got 'seaglider'" in stderr
    assert not out.exists()


def test_fuzz_base_runs():
    """The unmutated base the fuzz test starts from is valid and runs (so mutations matter)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "base.toml"
        path.write_text(toml_dumps(BASE))
        code, stderr = run_cli(["run", str(path), "--quiet", "--no-plot", "--out", f"{tmp}/o"])
        # it ran to its end, too short to form, and says so
        assert code == EXIT_FORMATION_FAILED, stderr
        assert "the initial formation was never reached" in stderr


# --- a NaN in the loop ---------------------------------------------------------------------------

NAN_AT = 6  # the formation sample in which the NaN appears


def nan_in_plant(monkeypatch):
    """V2's plant state turns NaN while it advances through sample NAN_AT."""
    from uuvsim.plant.kinematic import KinematicPlant

    original = KinematicPlant.advance

    def advance(self, dt):
        if self.time >= NAN_AT * 100.0 - 1e-6:  # Ts = 100 s in the paper scenario
            self._cmd[1, 0] = np.nan
        original(self, dt)

    monkeypatch.setattr(KinematicPlant, "advance", advance)
    return NAN_AT + 1, "not finite"  # samples 0..NAN_AT are logged; k = NAN_AT + 1 sees it


def nan_in_controller(monkeypatch):
    """V3's agent computes a NaN control in sample NAN_AT."""
    from uuvsim.agent.module import Agent

    original = Agent.act

    def act(self, decision):
        out = original(self, decision)
        if decision.k == NAN_AT and self.index == 3:
            out.applied = np.full_like(out.applied, np.nan)
        return out

    monkeypatch.setattr(Agent, "act", act)
    return NAN_AT, "non-finite control"  # sample NAN_AT is not logged


@pytest.mark.parametrize("inject", [nan_in_plant, nan_in_controller])
def test_nan_stops_the_run_with_a_valid_partial_log(inject, monkeypatch, tmp_path):
    logged, phrase = inject(monkeypatch)
    out = tmp_path / "out"
    code, stderr = run_cli(["run", str(PAPER), "--quiet", "--no-plot", "--out", str(out)])
    assert code == 2
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("uuvsim run: error: "), stderr
    assert str(PAPER) in lines[0] and phrase in lines[0] and f"sample {logged}" in lines[0]
    with xr.open_dataset(out / "trajectory.nc") as ds:
        assert ds.attrs["complete"] == 0
        assert ds.sizes["sample"] == logged
        assert list(ds["sample"].values) == list(range(logged))
        assert np.all(np.isfinite(ds["x"].values)) and np.all(np.isfinite(ds["y"].values))
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["samples"] == logged
    assert phrase in metrics["interrupted"]


def test_a_nan_in_a_glider_lowctrl_stops_the_mujoco_run_with_a_valid_partial_log(
    monkeypatch, tmp_path
):
    # V2's LOWCTRL state turns NaN in sample 3, so its commands do: the compiled flight refuses
    # them before any step, and the run stops as for a NaN anywhere else
    from controllers.lowctrl import GliderLowctrl

    original = GliderLowctrl.set_setpoint

    def set_setpoint(self, *args, **kwargs):
        applied = original(self, *args, **kwargs)
        if self.index == 1 and self.plant.time >= 3 * 30.0 - 1e-6:
            self._state[0]["cmd_pump"] = np.nan
        return applied

    monkeypatch.setattr(GliderLowctrl, "set_setpoint", set_setpoint)
    out, mujoco = tmp_path / "out", scenario_path("paper_sect5_mujoco")
    argv = ["run", str(mujoco), "--quiet", "--no-plot", "--out", str(out)]
    code, stderr = run_cli([*argv, "--set", "mission.samples=6"])
    # the error is one line; the faults left after the shortened mission are warned about first
    lines = [line for line in stderr.splitlines() if ": warning: " not in line]
    assert code == 2 and len(lines) == 1, stderr
    assert "sample 3: LOWCTRL command of V2 must be 3 finite numbers" in lines[0]
    with xr.open_dataset(out / "trajectory.nc") as ds:
        assert ds.attrs["complete"] == 0 and ds.sizes["sample"] == 4
        assert np.all(np.isfinite(ds["x"].values))


# --- Ctrl-C --------------------------------------------------------------------------------------


@pytest.mark.skipif(os.name != "posix", reason="needs a pseudo-terminal and SIGINT")
def test_ctrl_c_leaves_a_valid_partial_log(tmp_path):
    """SIGINT once the progress bar shows sampling: exit 130 and a partial log."""
    import termios

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "uuvsim.cli", "run", str(PAPER), "--no-plot", "--out", str(out)]
    cmd += ["--set", "mission.samples=5000"]  # far longer than the test waits
    # stderr on a pseudo-terminal, so that the progress bar is drawn and shows the run sampling
    master, slave = os.openpty()
    termios.tcsetwinsize(slave, (24, 120))  # a 0-column terminal would hide the bar
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    seen = b""
    try:
        deadline = time.monotonic() + 90
        while not re.search(rb"\b([3-9]|\d\d+)/5000\b", seen):  # a few samples done
            assert time.monotonic() < deadline, seen[-500:]
            assert proc.poll() is None, seen[-500:]
            if select.select([master], [], [], 0.5)[0]:
                seen += os.read(master, 4096)
        proc.send_signal(signal.SIGINT)
        try:
            code = proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            pytest.fail("the run was still sampling 20 s after SIGINT: the interrupt was lost")
        with contextlib.suppress(OSError):
            while select.select([master], [], [], 0.2)[0]:
                chunk = os.read(master, 4096)
                if not chunk:
                    break
                seen += chunk
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        os.close(master)
    tail = seen.decode(errors="replace")
    assert code == 130, tail[-1000:]
    assert "Traceback" not in tail
    assert "interrupted by the user" in tail
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["interrupted"] == "interrupted by the user"
    done = metrics["samples"]
    assert 3 <= done < 5000
    with xr.open_dataset(out / "trajectory.nc") as ds:
        assert ds.attrs["complete"] == 0
        assert ds.sizes["sample"] == done
        assert np.all(np.isfinite(ds["x"].values))
