"""CPU seconds and peak resident memory of one run, in the process that plans it.

A study's pool worker plans many runs, so the process's lifetime peak (``ru_maxrss``) says
nothing about one of them. On Linux, writing ``5`` to ``/proc/self/clear_refs`` resets the peak
(``VmHWM`` in ``/proc/self/status``) to the current resident size, so the peak read after the run
is that run's (with what the process already held: the interpreter, numba's kernels). Where that
is not possible the peak is None rather than a figure that would mislead.
"""

from __future__ import annotations

import time
from typing import Optional


def reset_peak() -> bool:
    """Reset this process's peak resident size to its current one (Linux); False where not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _peak_mb() -> Optional[float]:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


class RunResources:
    """``with RunResources() as r: ...`` then ``r.cpu_s`` (CPU seconds of this process, all its
    threads) and ``r.peak_mb`` (peak resident MB during the block, or None where the peak cannot
    be reset)."""

    def __enter__(self) -> "RunResources":
        self._resettable = reset_peak()
        self._c0 = time.process_time()
        self.cpu_s: float = 0.0
        self.peak_mb: Optional[float] = None
        return self

    def __exit__(self, *exc) -> None:
        self.cpu_s = time.process_time() - self._c0
        self.peak_mb = _peak_mb() if self._resettable else None

    def stats(self) -> dict:
        """The record's ``stats`` entries: ``cpu_s`` and ``peak_rss_mb``."""
        return {"cpu_s": self.cpu_s, "peak_rss_mb": self.peak_mb}
