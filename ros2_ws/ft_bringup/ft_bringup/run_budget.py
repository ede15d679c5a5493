"""Bounds on a run's size derived from this machine's memory and disk, checked before any work.

A run keeps every step's arrays in memory (the cores' record, the log reader's arrays, the nominal
twin of the summary: ``BYTES_PER_STEP_MEMORY`` per step, measured for the 4-joint robots with margin)
and writes at most ``BYTES_PER_STEP_LOG`` per step (the seven per-step messages uncompressed and
their index; zstd makes it about a sixth). A run whose estimate exceeds ``MEMORY_SHARE`` of the
available memory or ``DISK_SHARE`` of the free disk under its output is refused with the numbers.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from ft_scenario.model import Scenario

BYTES_PER_STEP_MEMORY = 8_000
BYTES_PER_STEP_LOG = 2_500
MEMORY_SHARE = 0.5
DISK_SHARE = 0.9


class RunBudgetError(ValueError):
    """A run that would not fit: one line with the numbers."""


def available_memory_bytes() -> int:
    """MemAvailable of /proc/meminfo (else the physical memory)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def _gb(x: float) -> str:
    return f"{x / 1e9:.3g} GB"


def check_budget(scenario: Scenario, out: str | os.PathLike, source: str = "scenario",
                 record: bool = True) -> int:
    """The run's step count, or RunBudgetError if its memory or log would not fit here."""
    steps = scenario.num_steps
    what = (f"{source}: run.duration_s / run.dt_s = {scenario.run.duration_s!r} / "
            f"{scenario.run.dt_s!r} s: {steps:.4g} steps")
    if steps < 1:
        raise RunBudgetError(f"{what}: a run needs at least one step")
    need = steps * BYTES_PER_STEP_MEMORY
    have = available_memory_bytes()
    if need > MEMORY_SHARE * have:
        raise RunBudgetError(f"{what} would need about {_gb(need)} of memory; {_gb(have)} available "
                             f"(at most {int(MEMORY_SHARE * have / BYTES_PER_STEP_MEMORY):,} steps fit)")
    if record:
        base = Path(out).absolute()
        while not base.exists() and base != base.parent:
            base = base.parent
        free = shutil.disk_usage(base).free
        log = steps * BYTES_PER_STEP_LOG
        if log > DISK_SHARE * free:
            raise RunBudgetError(f"{what} would write a log of up to {_gb(log)} into {out}; {_gb(free)} free "
                                 f"under {base}")
    return steps
