"""The many-trials path gives the same numbers as the one-trial path it shortcuts.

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


def _fail_on_three(n: int) -> int:
    if n == 3:
        raise ValueError("task 3 failed")
    return n


def test_pool_failure_is_raised_and_stops_handing_out_tasks():
    from scenarios.executors import ExecutorConfig, run_tasks

    with pytest.raises(ValueError, match="task 3 failed"):
        run_tasks(_fail_on_three, list(range(40)), executor=ExecutorConfig(workers=2))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_roc_auc_and_curve_equal_rankdata_and_roc_curve_bit_for_bit(seed):
    from scipy.stats import rankdata

    from psm.metrics import roc_auc_and_curve, roc_curve

    rng = np.random.default_rng(seed)
    n = 5000
    score = np.round(rng.normal(size=n), 1 + seed)  # many ties
    score[:50] = 0.0
    score[50:60] = -0.0
    label = rng.random(n) < 0.2 + 0.3 * (score > 0.5)
    n_pos, n_neg = int(label.sum()), int((~label).sum())
    ranks = rankdata(score)
    auc_reference = (float(ranks[label].sum()) - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg)
    auc, (fpr, tpr) = roc_auc_and_curve(score, label)
    fpr_ref, tpr_ref = roc_curve(score, label)
    assert auc == auc_reference
    assert fpr.tobytes() == fpr_ref.tobytes() and tpr.tobytes() == tpr_ref.tobytes()
    assert roc_auc_and_curve(score, np.zeros(n, bool)) == (None, None)
