"""Progress of long work: a bar on a terminal, a plain line now and then in a log file."""

from __future__ import annotations

import sys
import time


class Progress:
    """Count finished items of ``total`` and say how long the rest will take.

    On a terminal this is a tqdm bar. Otherwise (output to a file, a CI log) it prints one line
    every ``every_s`` seconds, with the estimated time left, and one at the end if it printed any,
    so that a log holds no bar's control characters.

    Parameters
    ----------
    total : int
        Items to do.
    label : str
        What is counted, for example ``"sweep"``.
    unit : str
        The items' name, for example ``"case"``.
    enabled : bool
        False: print nothing.
    """

    def __init__(self, total: int, label: str, unit: str, enabled: bool = True, every_s=30.0):
        self.total, self.label, self.unit = total, label, unit
        self.enabled = enabled and total > 0
        self.every_s = every_s
        self.done = 0
        self.t0 = self.last = time.monotonic()
        self.bar = None
        self.printed = False
        if self.enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=label, unit=unit)

    def update(self, n: int = 1) -> None:
        """Count ``n`` more items done."""
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
            return
        due = time.monotonic() - self.last >= self.every_s
        # the closing line only after a periodic one: a short job stays silent
        if self.enabled and (due or (self.done == self.total and self.printed)):
            self.last = time.monotonic()
            self.printed = True
            print(self.line(), file=sys.stderr, flush=True)

    def line(self) -> str:
        """``sweep: 120/1000 cases (12 %), 3.2 min so far, about 23.5 min left``."""
        elapsed = time.monotonic() - self.t0
        text = (
            f"{self.label}: {self.done}/{self.total} {self.unit}s "
            f"({100 * self.done / self.total:.0f} %), {elapsed / 60:.1f} min so far"
        )
        if 0 < self.done < self.total:
            text += f", about {elapsed / self.done * (self.total - self.done) / 60:.1f} min left"
        return text

    def close(self) -> None:
        """End the bar."""
        if self.bar is not None:
            self.bar.close()
