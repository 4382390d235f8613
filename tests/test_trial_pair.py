"""simulate_pair (a perturbed trial and its twin as the clean trial, from one run) equals
simulate_trial of both keys.

``sim.trial.simulate_pair`` keeps a perturbed trial's twin as the clean trial instead of
simulating it again; every field must equal ``simulate_trial``'s for each key.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim.trial import TrialKey, simulate_pair, simulate_trial


def _assert_same_trial(a, b) -> None:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name in ("truth", "twin_truth"):
            if x is None or y is None:
                assert x is None and y is None, f.name
                continue
            for g in dataclasses.fields(x):
                np.testing.assert_array_equal(getattr(x, g.name), getattr(y, g.name),
                                              err_msg=f"{f.name}.{g.name}")
        elif f.name == "labels":
            for g in dataclasses.fields(x):
                np.testing.assert_array_equal(getattr(x, g.name), getattr(y, g.name),
                                              err_msg=f"labels.{g.name}")
        elif f.name == "site_truths":
            assert x.keys() == y.keys()
            for site in x:
                for g in dataclasses.fields(x[site]):
                    np.testing.assert_array_equal(getattr(x[site], g.name),
                                                  getattr(y[site], g.name))
        elif isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name


@pytest.mark.parametrize("participant,speed,trial", [("p2", "fast", 0), ("p4", "fast", 1)])
def test_simulate_pair_is_simulate_trial_of_both_keys(participant, speed, trial):
    key = TrialKey(participant=participant, speed=speed, seed=3, trial=trial, perturb=True)
    clean, perturbed = simulate_pair(key)
    assert clean.key.perturb is False and perturbed.key.perturb is True
    _assert_same_trial(clean, simulate_trial(dataclasses.replace(key, perturb=False)))
    _assert_same_trial(perturbed, simulate_trial(key))
