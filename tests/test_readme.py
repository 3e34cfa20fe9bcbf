"""The README's Python example runs as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_python_example_runs_and_prints_the_formation(capsys):
    text = README.read_text()
    (example,) = re.findall(r"## In Python\n\n```python\n(.*?)```", text, re.S)
    exec(compile(example, "README.md", "exec"), {})
    settled, shape = capsys.readouterr().out.splitlines()[-2:]  # after the solver's banner
    assert int(settled.split()[0]) > 0
    assert shape == "(80, 5, 3)"


def test_the_environment_examples_run_and_print_what_the_readme_says(capsys):
    text = README.read_text()
    section = text.split("## As a dm_control environment\n", 1)[1].split("\n## ", 1)[0]
    pid, zoo = re.findall(r"```python\n(.*?)```", section, re.S)
    exec(compile(pid, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()[-1]
    claimed = re.search(r'print\(f"PID heading: return \{total:\.1f\}"\)  # (\S+);', pid)[1]
    assert printed == f"PID heading: return {claimed.replace('−', '-')}"
    scope = {}
    exec(compile(zoo, "README.md", "exec"), scope)
    assert scope["env"].agents == [] and set(scope["rewards"]) == {"V2", "V3"}
    assert all(scope["truncations"].values()) or all(scope["terminations"].values())


def test_the_environment_reference_lists_every_observed_field():
    from uuvsim.envs.observations import FIELDS

    reference = (README.parent / "uuvsim" / "envs" / "README.md").read_text()
    for field in FIELDS:
        assert f"| `{field}` |" in reference, field


def test_the_readme_stays_a_short_users_guide():
    lines = README.read_text().splitlines()
    assert len(lines) <= 300
    assert not any("issue" in line.lower() for line in lines)  # history lives in the commits
