"""Where the start-up of a command goes: seconds since the process started, per phase.

`workbench run` reports `startup_s` (process start to its first step) in its summary, and with
`--profile-start` prints every phase on stderr. On Linux the process start comes from /proc/self/stat
(10 ms resolution), so interpreter start-up and imports count; elsewhere the clock starts when this
module is imported.
"""

from __future__ import annotations

import gc
import os
import sys
import time

_IMPORTED = time.perf_counter()


def _started_since_boot() -> float | None:
    """Process start in s since boot (the clock of CLOCK_BOOTTIME), or None where unknown."""
    try:
        with open("/proc/self/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
        return int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22, starttime, in clock ticks
    except (OSError, ValueError, IndexError, AttributeError):
        return None


_STARTED = _started_since_boot() if sys.platform.startswith("linux") else None


def process_age() -> float:
    """Seconds since the process started (since this module was imported where that is unknown)."""
    if _STARTED is not None:
        return time.clock_gettime(time.CLOCK_BOOTTIME) - _STARTED
    return time.perf_counter() - _IMPORTED


#: what `process_age` counts from, for messages
CLOCK_ORIGIN = "process start" if _STARTED is not None else "CLI start"


class StartProfile:
    """Phase marks: `mark(name)` records that phase `name` ended now, in s of wall time since process
    start and in s of this process's CPU time (which other load on the machine does not inflate)."""

    def __init__(self) -> None:
        self.marks: list[tuple[str, float, float]] = []
        self._gc_held = False
        self.mark("interpreter, CLI imports")

    def hold_gc(self) -> None:
        """Pause the cyclic garbage collector until `release_gc`: start-up builds many objects that live on
        (modules, the decoded spec), and the collector would scan them again and again for nothing."""
        if gc.isenabled():
            gc.disable()
            self._gc_held = True

    def release_gc(self) -> None:
        """Resume the collector if `hold_gc` paused it (safe to call twice)."""
        if self._gc_held:
            self._gc_held = False
            gc.enable()

    def mark(self, name: str) -> float:
        """Record the end of phase `name`; returns the wall age (s)."""
        age = process_age()
        self.marks.append((name, age, time.process_time()))
        return age

    @property
    def cpu(self) -> float:
        """CPU seconds of the process at the last mark."""
        return self.marks[-1][2]

    def lines(self) -> list[str]:
        """One line per phase: wall and CPU seconds it took, and the wall age when it ended."""
        out = [f"start-up, s since {CLOCK_ORIGIN}:{'wall':>22} {'cpu':>7} {'ended at':>9}"]
        wall0 = cpu0 = 0.0
        for name, age, cpu in self.marks:
            out.append(f"  {name:<44} {age - wall0:7.3f} {cpu - cpu0:7.3f} {age:9.3f}")
            wall0, cpu0 = age, cpu
        return out
