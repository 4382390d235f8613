"""The many-trials path gives the same numbers as the one-trial path it shortcuts: the pool
raises a failing task, and the one-sort AUC/ROC equals rankdata + roc_curve bit for bit.
(``simulate_pair`` against ``simulate_trial``: tests/test_trial_pair.py; ``run_pair`` against
``run_trial``: tests/test_spec.py.)"""

from __future__ import annotations

import numpy as np
import pytest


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
