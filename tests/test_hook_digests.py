"""Bit-identity of the stumbles' disturbance arrays (``sim.perturb.PerturbationHook``) for every
kind on three trials each, so that speed work on ``sim.perturb`` cannot change a bit.

The digests (``tests/data/hook_digests.json``) were recorded on the plan-speed branch at 742a070
(after the push's lift was made exactly 0 outside its step, before ``push_lean``'s integration was
cached); record them again (``python tests/test_hook_digests.py``) only on the code
before a change under test, never after it.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sim.perturb import KINDS, PerturbationConfig
from sim.trial import SimulationConfig, TrialKey, TrialRun
from tests.test_checksums import digest_array

DATA = Path(__file__).resolve().parent / "data" / "hook_digests.json"
TRIALS = (("p1", "medium", 0), ("p3", "slow", 1), ("p5", "fast", 2))
KEYS = [(kind, *trial) for kind in KINDS for trial in TRIALS]


def hook_digests(kind: str, participant: str, speed: str, seed: int) -> dict[str, str]:
    """Digests of the hook's per-interval arrays and of the drawn stumble."""
    config = SimulationConfig(perturbation=PerturbationConfig(kinds=(kind,)))
    run = TrialRun(TrialKey(participant, speed, seed=seed, trial=0, perturb=True), config)
    hook = run.hook
    out = {name: digest_array(getattr(hook, f"_{name}"))
           for name in ("force", "shift", "rotvec", "offset", "friction", "active")}
    out["perturbation"] = digest_array(
        [json.dumps(p.to_dict(), sort_keys=True, default=float.hex) for p in run.perturbations])
    return out


def _name(key) -> str:
    return "-".join(str(v) for v in key)


def write_digests() -> None:
    """Record the digests of the code as it is (run this file as a script)."""
    DATA.write_text(json.dumps({_name(k): hook_digests(*k) for k in KEYS}, indent=1,
                               sort_keys=True) + "\n")


@pytest.mark.parametrize("key", KEYS, ids=_name)
def test_hook_arrays_are_bit_identical_to_the_recorded_digests(key):
    stored = json.loads(DATA.read_text())[_name(key)]
    digests = hook_digests(*key)
    differ = [k for k, v in stored.items() if digests.get(k) != v]
    assert not differ, f"{_name(key)}: hook digests differ: {differ}"


if __name__ == "__main__":
    write_digests()
