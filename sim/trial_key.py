"""What identifies a trial: :class:`TrialKey` (participant, speed, seed, repetition, stumbles).

Its own module, importing nothing heavy (no MuJoCo, no SciPy), so that a command line can validate
and name trials before it loads the simulation; ``sim.trial`` re-exports it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from psm.errors import OptionError
from sim.motions import SPEEDS
from sim.participants import PARTICIPANTS
from sim.seeding import trial_seed_sequence


@dataclass(frozen=True)
class TrialKey:
    """What identifies a trial. Validated on construction, with one-line errors.

    Attributes:
        participant: participant id (``sim.participants.PARTICIPANTS``).
        speed: ``slow``, ``medium`` or ``fast``.
        seed: base seed (>= 0) of the run or dataset.
        trial: repetition index (>= 0) within (participant, speed).
        perturb: inject stumbles (drawn from the seed) or not.
    """

    participant: str = "p1"
    speed: str = "medium"
    seed: int = 0
    trial: int = 0
    perturb: bool = False

    def __post_init__(self) -> None:
        if self.participant not in PARTICIPANTS:
            raise OptionError(f"participant must be one of {', '.join(PARTICIPANTS)}; "
                              f"got {self.participant!r}")
        if self.speed not in SPEEDS:
            raise OptionError(f"speed must be one of {', '.join(SPEEDS)}; got {self.speed!r}")
        for name in ("seed", "trial"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise OptionError(f"{name} must be a non-negative integer; got {value!r}")

    def seed_sequence(self) -> np.random.SeedSequence:
        return trial_seed_sequence(self.seed, participant=self.participant, speed=self.speed,
                                   trial=self.trial)

    def name(self) -> str:
        """File-name stem, e.g. ``p1-fast-s0-t003-perturbed``."""
        kind = "perturbed" if self.perturb else "clean"
        return f"{self.participant}-{self.speed}-s{self.seed}-t{self.trial:03d}-{kind}"

    def to_dict(self) -> dict:
        return asdict(self)
