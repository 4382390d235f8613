import numpy as np
import pandas as pd

from scenarios.baselines import BASELINES, BaselineConfig

CFG = BaselineConfig()


def _rec(t, gyr, acc):
    return pd.DataFrame(
        {"t": t, **{f"gyr_{a}": gyr[:, i] for i, a in enumerate("xyz")},
         **{f"acc_{a}": acc[:, i] for i, a in enumerate("xyz")}}
    )


def _still(t):
    acc = np.tile([0.0, 0.0, 9.81], (t.size, 1))
    return np.zeros((t.size, 3)), acc


def test_nothing_flags_a_person_at_rest():
    t = np.arange(0, 10, 0.01)
    rec = _rec(t, *_still(t))
    for name, fn in BASELINES.items():
        assert not fn(rec, CFG).any(), name


def test_bourke_lyons_needs_both_speed_and_angle():
    t = np.arange(0, 10, 0.01)
    gyr, acc = _still(t)
    fast_and_far = (t > 5) & (t < 5.4)  # 4 rad/s pitch for 0.4 s: 1.6 rad of trunk rotation
    gyr[fast_and_far, 1] = 4.0
    flags = BASELINES["bourke_lyons_2008"](_rec(t, gyr, acc), CFG)
    assert flags[(t > 5.3) & (t < 6.0)].all() and not flags[t < 5].any()
    gyr2, _ = _still(t)
    brief = (t > 5) & (t < 5.1)  # 4 rad/s for 0.1 s: only 0.4 rad, below 0.59
    gyr2[brief, 1] = 4.0
    assert not BASELINES["bourke_lyons_2008"](_rec(t, gyr2, acc), CFG).any()


def test_bourke_2007_impact_and_free_fall():
    t = np.arange(0, 10, 0.01)
    gyr, acc = _still(t)
    acc[500] = [0, 0, 40.0]  # 4 g impact
    acc[800] = [0, 0, 2.0]  # 0.2 g free fall
    flags = BASELINES["bourke_2007_acc"](_rec(t, gyr, acc), CFG)
    assert flags[500:600].all() and flags[800:900].all() and not flags[:500].any()
