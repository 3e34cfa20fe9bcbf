"""Progress of long work in a log file: periodic plain lines with the time left."""

from uuvsim.progress import Progress


def test_plain_lines_with_time_left_when_not_on_a_terminal(capsys, monkeypatch):
    clock = iter(float(t) for t in range(0, 1000, 20))  # each call: 20 s later
    monkeypatch.setattr("uuvsim.progress.time.monotonic", lambda: next(clock))
    bar = Progress(4, "sweep", "case", every_s=30.0)
    for _ in range(4):
        bar.update()
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("sweep: 2/4 cases (50 %)") and "min left" in lines[0]
    assert lines[-1].startswith("sweep: 4/4 cases (100 %)") and "left" not in lines[-1]
    assert "\r" not in "".join(lines)


def test_a_short_job_stays_silent(capsys):
    bar = Progress(3, "run", "sample")
    for _ in range(3):
        bar.update()
    assert capsys.readouterr().err == ""
