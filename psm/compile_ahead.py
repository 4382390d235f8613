"""Compile the PSM kernel in a second process while the command does other work (cold start).

numba compiles :func:`psm.kernel.psm_run_kernel` (and :func:`psm.kernel.psm_step_kernel` under
it) the first time a set-up runs and keeps the machine code in its on-disk cache (``cache=True``;
``NUMBA_CACHE_DIR`` if set, else ``__pycache__`` beside the sources). On a fresh install that
first compilation costs about 7-8 s of one core (docs/performance.md, "Cold start"), which a
command with other work before its first PSM call (simulating, recording, drawing) can overlap:

    ahead = compile_ahead.start()      # first thing: a child process compiles the default set-up
    ...                                # simulate, record, draw, on this process's core
    ahead.wait()                       # before the first PSM call; it then loads from the cache

The child (``python -m psm.compile_ahead``) builds the default :class:`psm.model.PSM`, checks
whether numba's cache already holds the kernel for its argument types (then it exits at once),
and else runs the kernel on one sample, which compiles it into the cache. Nothing depends on
the child: if it fails, is slow or is cancelled, the parent compiles the kernel itself on its
first call, as it would without it. A parent whose own set-up compiles other code (another
integrator, error metric, Euler sequence, ...: other argument types, see
:func:`kernel_argument_types`) cancels the child (:meth:`BackgroundCompile.cancel`), which would
only take the other core. The gain needs a second core; on one core the two processes take
turns and the first run is as slow as without.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from psm.model import PSM

WAIT_TIMEOUT_S = 120.0
"""The longest :meth:`BackgroundCompile.wait` waits for the child (a compile takes 7-8 s of one
core; then the parent stops waiting and compiles itself)."""


def _one_sample_arguments(psm: PSM) -> tuple:
    """The arguments of ``psm_run_kernel`` for one first sample of ``psm``'s set-up, of exactly
    the types :meth:`psm.model.PSM.run` passes (what numba compiles for): upright, at rest."""
    import numpy as np

    from psm.kernel import N_OUT

    quats = np.array([[1.0, 0.0, 0.0, 0.0]])
    rates = np.zeros((1, 3))
    acc = np.array([[0.0, 0.0, psm.params.g]])
    dts = np.array([1.0 / psm.rate_hz])
    resets = np.ones(1, dtype=np.int64)  # a first sample: the pendulum is set, not integrated
    state = np.zeros_like(psm.state.vector)
    return (quats, rates, acc, dts, resets, psm._params, psm._pmap, psm._lowpass, psm._basis,
            psm._weight, state, np.empty((1, N_OUT)), *psm._selectors)


def kernel_argument_types(psm: PSM) -> tuple:
    """numba's types of ``psm_run_kernel``'s arguments for ``psm``'s set-up: two set-ups with
    equal types run the same compiled code (the values do not matter)."""
    from numba import typeof

    return tuple(typeof(a) for a in _one_sample_arguments(psm))


def kernel_is_cached(psm: PSM) -> bool:
    """Whether numba's on-disk cache holds ``psm_run_kernel`` compiled for ``psm``'s set-up
    (its index lists the argument types for these sources, this numba and this CPU).

    Reads numba's cache index through its ``Dispatcher._cache`` (numba's own key and index
    file; not a public interface): on any change there this says False, and the child compiles
    as a first call would (its cost, not a wrong result)."""
    from psm.kernel import psm_run_kernel

    try:
        cache = psm_run_kernel._cache
        key = cache._index_key(kernel_argument_types(psm), psm_run_kernel.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # any numba-internal change: treat as not cached
        return False


def compile_kernel(psm: PSM) -> None:
    """Compile (or load from the cache) ``psm_run_kernel`` for ``psm``'s set-up by running it on
    one first sample."""
    from psm.kernel import psm_run_kernel

    psm_run_kernel(*_one_sample_arguments(psm))


class BackgroundCompile:
    """A child process compiling the default set-up's kernel into numba's cache."""

    def __init__(self, process: subprocess.Popen | None) -> None:
        self._process = process

    def wait(self, timeout_s: float = WAIT_TIMEOUT_S) -> None:
        """Wait for the child to finish (at most ``timeout_s``; then it is stopped). Safe to
        call more than once, and after :meth:`cancel`."""
        p = self._process
        if p is None:
            return
        try:
            p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        self._process = None

    def cancel(self) -> None:
        """Stop the child (it has nothing the parent needs: another set-up's kernel)."""
        p = self._process
        if p is not None and p.poll() is None:
            p.terminate()
        self.wait()

    def serves(self, psm: PSM) -> bool:
        """Whether the child compiles the kernel ``psm`` runs (the default set-up's types)."""
        from psm.model import PSM

        return kernel_argument_types(psm) == kernel_argument_types(PSM(rate_hz=psm.rate_hz))

    def before_first_call(self, psm: PSM) -> None:
        """What a command calls with its PSM before running it: wait for the child if it
        compiles this set-up's kernel, else stop it."""
        if self._process is None:
            return
        if self.serves(psm):
            self.wait()
        else:
            self.cancel()


def start() -> BackgroundCompile:
    """Start the child process (``python -m psm.compile_ahead``) that compiles the default
    set-up's kernel into numba's cache, unless ``PSM_TESTBED_NO_COMPILE_AHEAD`` is set (to any
    value) or this process has a single core; returns its handle. It imports and checks the
    cache itself, so starting it costs this process only the spawn (a few ms)."""
    if os.environ.get("PSM_TESTBED_NO_COMPILE_AHEAD") is not None or _cores() < 2:
        return BackgroundCompile(None)
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[1])  # the child imports this same psm package
    env["PYTHONPATH"] = os.pathsep.join([root, env["PYTHONPATH"]]) if env.get("PYTHONPATH") \
        else root
    try:
        process = subprocess.Popen([sys.executable, "-m", "psm.compile_ahead"], env=env,
                                   stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)
    except OSError:
        return BackgroundCompile(None)
    return BackgroundCompile(process)


def _cores() -> int:
    """Cores this process may run on (its CPU affinity where the platform has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def main() -> int:
    """The child: compile the default set-up's kernel unless the cache already holds it."""
    from psm.model import PSM

    psm = PSM(rate_hz=100.0)
    if not kernel_is_cached(psm):
        compile_kernel(psm)
    return 0


if __name__ == "__main__":
    sys.exit(main())
