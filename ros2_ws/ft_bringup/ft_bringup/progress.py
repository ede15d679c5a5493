"""A progress bar for long work on stderr: items done of the total, the current item, its sim time and
rate. On a terminal one line updated in place (at most ``REFRESH_S`` apart); otherwise one line per
item when it starts; ``quiet``: nothing at all.

Used by ``ft run`` (one scenario) and ``ft run paper`` (many); ``sim`` has the signature of the direct
runner's progress callback ``(step, steps, stage)``, so any loop that reports steps can drive it.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

REFRESH_S = 0.1
WIDTH = 24


class ProgressBar:
    """``start(item)`` for each item, ``sim(step, steps, stage)`` while it runs, ``close()`` at the end."""

    def __init__(self, total: int, quiet: bool = False, stream: TextIO | None = None) -> None:
        self.total, self.quiet = max(int(total), 1), quiet
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.index = 0
        self.item = ""
        self.dt_s: float | None = None
        self._item_t0 = self._last_draw = 0.0
        self._text = ""

    def start(self, item: str, dt_s: float | None = None) -> None:
        """The next item (``dt_s``: its step, for the sim time)."""
        self.index += 1
        self.item, self.dt_s = item, dt_s
        self._item_t0 = time.perf_counter()
        if self.quiet:
            return
        if self.tty:
            self._draw(f"{self.item}: starting", force=True)
        else:
            print(f"[{self.index}/{self.total}] {self.item}", file=self.stream, flush=True)

    def sim(self, step: int, steps: int, stage: str) -> None:
        """Where the current item's loop is: step of steps, the supervisor's stage."""
        if self.quiet or not self.tty:
            return
        elapsed = time.perf_counter() - self._item_t0
        rate = f"{step / elapsed:6.0f} steps/s" if elapsed > 0 else ""
        where = (f"t = {step * self.dt_s:6.2f} / {steps * self.dt_s:.2f} s" if self.dt_s
                 else f"step {step}/{steps}")
        self._draw(f"{self.item}: {where}  {rate}  {stage.lower()}")

    def note(self, text: str) -> None:
        """A phase of the current item without steps (e.g. 'figures')."""
        if not self.quiet and self.tty:
            self._draw(f"{self.item}: {text}", force=True)

    def _draw(self, detail: str, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self._last_draw < REFRESH_S:
            return
        self._last_draw = now
        done = self.index - 1
        fill = WIDTH * done // self.total
        text = f"[{'#' * fill}{'.' * (WIDTH - fill)}] {self.index}/{self.total} {detail}"
        pad = max(0, len(self._text) - len(text))
        self._text = text
        print(f"\r{text}{' ' * pad}", end="", file=self.stream, flush=True)

    def close(self) -> None:
        """End the bar's line (a terminal's)."""
        if not self.quiet and self.tty and self._text:
            print(file=self.stream, flush=True)
            self._text = ""
