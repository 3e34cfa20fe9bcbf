"""What a LOWCTRL design must meet: margins, overshoots, bandwidth (``uuvsim tune``'s options).

Apart from :mod:`uuvsim.tools.tune` so that the command line can offer them without loading the
design's heavy dependencies (python-control, MuJoCo).
"""

from __future__ import annotations

from dataclasses import dataclass

MIN_PHASE_MARGIN_DEG = 55.0  # deg, worst over dive and climb
MIN_GAIN_MARGIN_DB = 8.0  # dB, worst over dive and climb
MAX_LINEAR_OVERSHOOT = 5.0  # %, of the linear step
MAX_NONLINEAR_OVERSHOOT = 8.0  # %, of the 30 deg step on the MuJoCo plant (10 % the limit)


@dataclass(frozen=True)
class DesignTargets:
    """What a design must meet (``uuvsim tune --phase-margin ... --max-bandwidth ...``).

    Attributes
    ----------
    phase_margin_deg, gain_margin_db : float
        The least margins, worst over dive and climb.
    overshoot_pct : float
        The largest overshoot of the linear steps.
    nonlinear_overshoot_pct : float
        The largest overshoot of the 30 deg heading step flown on MuJoCo.
    max_bandwidth_rad_s : float or None
        The highest crossover frequency of either loop (None: any).
    """

    phase_margin_deg: float = MIN_PHASE_MARGIN_DEG
    gain_margin_db: float = MIN_GAIN_MARGIN_DB
    overshoot_pct: float = MAX_LINEAR_OVERSHOOT
    nonlinear_overshoot_pct: float = MAX_NONLINEAR_OVERSHOOT
    max_bandwidth_rad_s: float | None = None

    def meets(self, gm: float, pm: float, wc: float) -> bool:
        """Whether loop margins and crossover meet the targets."""
        fast = self.max_bandwidth_rad_s is not None and wc > self.max_bandwidth_rad_s
        return pm >= self.phase_margin_deg and gm >= self.gain_margin_db and not fast
