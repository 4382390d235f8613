"""Seed derivation: every random number in the testbed comes from here.

A trial is keyed by ``(base_seed, participant, speed, trial)``; each consumer of randomness
(motion variability, perturbations, sensor noise, ...) draws from its own named stream of that
trial. Keys are mapped to integers with CRC-32, which is stable across Python versions and
processes (unlike ``hash``), so a trial's numbers never depend on execution order, on the worker
that ran it, or on which other trials exist.
"""

from __future__ import annotations

import zlib

import numpy as np


def _key(word: str) -> int:
    return zlib.crc32(word.encode("utf-8"))


def trial_seed_sequence(
    base_seed: int, *, participant: str, speed: str, trial: int
) -> np.random.SeedSequence:
    """The ``SeedSequence`` of one trial.

    Adding or removing other trials never changes this one, because the key holds no position.
    """
    if base_seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {base_seed}")
    if trial < 0:
        raise ValueError(f"trial must be a non-negative integer, got {trial}")
    return np.random.SeedSequence([int(base_seed), _key(participant), _key(speed), int(trial)])


def stream(seq: np.random.SeedSequence, name: str) -> np.random.Generator:
    """An independent ``Generator`` for the named consumer (``"motion"``, ``"sensor"``) of ``seq``.

    The same (sequence, name) always gives the same generator state.
    """
    child = np.random.SeedSequence(
        entropy=seq.entropy, spawn_key=(*seq.spawn_key, _key(name)), pool_size=seq.pool_size
    )
    return np.random.default_rng(child)
