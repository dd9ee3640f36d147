"""Time left in a long training loop, from the pace of the steps this run has done.

A resumed run counts only its own steps: the steps of an earlier sitting, at another pace or on another
machine, say nothing of this one's. The clock is injected so that a test can drive it.
"""
from __future__ import annotations

import time
from typing import Callable


class Eta:
    """Seconds left to reach `total` steps, measured from `done` steps at construction."""

    def __init__(self, done: int, total: int, clock: Callable[[], float] = time.monotonic):
        self.clock, self.start, self.first, self.total = clock, clock(), done, total

    def seconds(self, done: int) -> float | None:
        """Time left at `done` steps; None before this run has made a step (no pace yet)."""
        ran = done - self.first
        if ran <= 0:
            return None
        return max(0, self.total - done) * (self.clock() - self.start) / ran

    def text(self, done: int) -> str:
        """`ETA 1 h 05 min`, `ETA 4 min 10 s`, or `ETA ?` before the first step."""
        s = self.seconds(done)
        if s is None:
            return "ETA ?"
        s = round(s)
        if s >= 3600:
            return f"ETA {s // 3600} h {s % 3600 // 60:02d} min"
        return f"ETA {s // 60} min {s % 60:02d} s"
