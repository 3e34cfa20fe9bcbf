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
