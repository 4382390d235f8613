"""Where the first ``PSM.run`` of a process spends its numba compilation (docs/performance.md,
"Cold start").

Run from the repository root with an empty cache, e.g.::

    NUMBA_CACHE_DIR=$(mktemp -d) python tests/compile_profile.py

It runs a default ``PSM`` over two seconds of synthetic sway and prints the CPU time of that
first run, then each compiled function's own CPU time (its compilation minus the compilations
of the functions it called, from ``numba.core.event`` compile events) and how many functions
were compiled. With a warm cache the compile list is empty. Not a test (no ``test_`` prefix).
"""

from __future__ import annotations

import collections
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from numba.core import event


class _SelfTime(event.Listener):
    """Own CPU time [s] of each compiled function (nested compilations subtracted)."""

    def __init__(self) -> None:
        self.seconds: collections.Counter[str] = collections.Counter()
        self.compilations = 0
        self._stack: list[list] = []

    def on_start(self, ev) -> None:
        self._stack.append([ev.data["dispatcher"].py_func.__qualname__, time.process_time(), 0.0])

    def on_end(self, ev) -> None:
        name, start, children = self._stack.pop()
        spent = time.process_time() - start
        self.seconds[name] += spent - children
        self.compilations += 1
        if self._stack:
            self._stack[-1][2] += spent


def main() -> None:
    listener = _SelfTime()
    event.register("numba:compile", listener)
    from psm.model import PSM
    from psm.synthetic_recordings import sway_recording

    recording = sway_recording(seconds=2.0, rate_hz=100.0, rng=np.random.default_rng(0))
    start = time.process_time()
    PSM(rate_hz=100.0).run(recording)
    total = time.process_time() - start
    print(f"first PSM.run: {total:.2f} s CPU; {len(listener.seconds)} functions compiled "
          f"({listener.compilations} compilations)")
    for name, seconds in listener.seconds.most_common():
        print(f"  {seconds:6.2f} s  {name}")


if __name__ == "__main__":
    main()
