"""Is a paced graph keeping real time? The achieved step rate, how far behind the schedule it is, and
overruns, from the sim times the runner sees, like a controller manager reporting missed cycles.

``RateWatch.update(sim_s, wall_s)`` takes each new sim time with the wall time it was seen (the
runner's monitor gets one every 100 steps). Measured from the first sim time seen (start-up excluded):
the achieved rate [steps/s] since then and over the last window, ``behind_s`` = wall time elapsed
minus sim time elapsed / pace, and ``overruns``: windows of ``window_s`` sim time that took more than
``OVERRUN_TOLERANCE`` longer than their real-time budget. ``warning()`` returns one line, once, when
the graph has fallen ``BEHIND_WARN_S`` behind (below real time beyond scheduling jitter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

OVERRUN_TOLERANCE = 0.02  # a window may take 2 % longer than its budget before it counts as an overrun
BEHIND_WARN_S = 0.1  # warn once the graph is this far behind its schedule [s wall]


@dataclass
class RateWatch:
    """Achieved rate and overruns of a graph paced at ``pace`` x real time with steps of ``dt_s``."""

    dt_s: float
    pace: float = 1.0
    window_s: float = 0.5
    first: tuple[float, float] | None = None  # (sim, wall) of the first sim time seen
    last: tuple[float, float] | None = None
    window_start: tuple[float, float] | None = None
    overruns: int = 0
    windows: int = 0
    window_rate: float = float("nan")
    worst_behind_s: float = 0.0
    hint: str = "a lower --rate"  # what the warning suggests
    _warned: bool = field(default=False, repr=False)

    @property
    def target_steps_s(self) -> float:
        return self.pace / self.dt_s

    def update(self, sim_s: float, wall_s: float) -> None:
        if self.first is None:
            self.first = self.last = self.window_start = (sim_s, wall_s)
            return
        if sim_s <= self.last[0]:
            return
        self.last = (sim_s, wall_s)
        self.worst_behind_s = max(self.worst_behind_s, self.behind_s)
        ws, ww = self.window_start
        if sim_s - ws >= self.window_s - 1e-9:
            took, budget = wall_s - ww, (sim_s - ws) / self.pace
            self.windows += 1
            self.overruns += took > budget * (1 + OVERRUN_TOLERANCE)
            self.window_rate = (sim_s - ws) / self.dt_s / took if took > 0 else float("inf")
            self.window_start = (sim_s, wall_s)

    @property
    def rate_steps_s(self) -> float:
        """Steps per wall second since the first sim time seen (nan before two)."""
        if self.first is None or self.last is self.first or self.last[1] <= self.first[1]:
            return float("nan")
        return (self.last[0] - self.first[0]) / self.dt_s / (self.last[1] - self.first[1])

    @property
    def behind_s(self) -> float:
        """Wall time elapsed minus the sim time elapsed / pace since the first sim time [s] (> 0: late)."""
        if self.first is None or self.last is None:
            return 0.0
        return (self.last[1] - self.first[1]) - (self.last[0] - self.first[0]) / self.pace

    def line(self) -> str:
        """'rate 998 steps/s (target 1000), last 0.5 s 1001, behind 3 ms, overruns 0/7'."""
        return (f"rate {_num(self.rate_steps_s)} steps/s (target {self.target_steps_s:.0f}), last "
                f"{self.window_s:g} s {_num(self.window_rate)}, behind {1e3 * self.behind_s:4.0f} ms, "
                f"overruns {self.overruns}/{self.windows}")

    def warning(self) -> str | None:
        """One warning, the first time the graph is ``BEHIND_WARN_S`` behind; None otherwise."""
        if self._warned or self.behind_s < BEHIND_WARN_S:
            return None
        self._warned = True
        return (f"below real time: {self.rate_steps_s:.0f} steps/s against {self.target_steps_s:.0f}, "
                f"{1e3 * self.behind_s:.0f} ms behind; this machine cannot hold the pace here (try {self.hint})")


def _num(x: float) -> str:
    return "    -" if math.isnan(x) else f"{x:5.0f}"
