import numpy as np
import pytest

from psm.metrics import (
    detect_events,
    false_alarms_per_hour,
    flag_episodes,
    flagged_from_levels,
    frame_scores,
)


def test_flags_are_medium_or_low():
    assert flagged_from_levels(["high", "medium", "low", "high"]).tolist() == [0, 1, 1, 0]


def test_confusion_counts_by_hand():
    flagged = np.array([1, 1, 0, 0, 1, 0], bool)
    unsafe = np.array([1, 0, 0, 1, 1, 0], bool)
    scored = np.array([1, 1, 1, 1, 1, 0], bool)  # last frame not scored
    s = frame_scores(flagged, unsafe, scored)
    assert (s.true_positive, s.true_negative, s.false_positive, s.false_negative) == (2, 1, 1, 1)
    assert s.success_percent == pytest.approx(60.0)
    assert s.sensitivity == pytest.approx(2 / 3)
    assert s.specificity == pytest.approx(1 / 2)
    assert s.balanced_accuracy == pytest.approx((2 / 3 + 1 / 2) / 2)


def test_always_safe_on_all_safe_trial_has_no_sensitivity():
    n = 10
    s = frame_scores(np.zeros(n, bool), np.zeros(n, bool), np.ones(n, bool))
    assert s.success_percent == 100.0
    assert s.sensitivity is None and s.balanced_accuracy is None
    assert s.specificity == 1.0


def test_no_scored_frames_is_an_error():
    with pytest.raises(ValueError, match="no scored frames"):
        frame_scores(np.zeros(3, bool), np.zeros(3, bool), np.zeros(3, bool))


def test_event_detection_and_latency():
    t = np.arange(0, 10, 0.1)
    flagged = (t >= 4.3) & (t < 4.8)
    events = [("trip", 4.0, 0.3), ("push", 7.0, 0.2)]
    out = detect_events(t, flagged, np.ones_like(flagged), events, grace_s=0.5)
    assert out[0].detected and out[0].latency_s == pytest.approx(0.3)
    assert not out[1].detected and out[1].latency_s is None


def test_episodes_merge_across_short_gaps():
    t = np.arange(0, 20, 0.1)
    flagged = ((t > 1) & (t < 2)) | ((t > 2.5) & (t < 3)) | ((t > 10) & (t < 11))
    assert flag_episodes(t, flagged, merge_gap_s=1.0) == 2
    assert flag_episodes(t, flagged, merge_gap_s=0.1) == 3
    rate = false_alarms_per_hour(t, flagged, np.ones_like(flagged), merge_gap_s=1.0)
    assert rate == pytest.approx(2 / ((t[-1] - t[0]) / 3600))


# ----- threshold-free metrics -------------------------------------------------------------

from psm.metrics import (  # noqa: E402
    DetectionCurve,
    detection_curve,
    episode_intervals,
    episodes_at,
    roc_auc,
    roc_curve,
    threshold_for_budget,
    trailing_max_between,
    window_peaks,
)


def test_auc_perfect_reversed_constant_and_ties():
    y = np.array([0, 0, 1, 1, 0, 1], bool)
    perfect = y.astype(float) + 0.1 * np.arange(6)  # every positive above every negative
    assert roc_auc(perfect, y) == 1.0
    assert roc_auc(-perfect, y) == 0.0
    assert roc_auc(np.zeros(6), y) == 0.5
    # one positive tied with one negative, otherwise separated: (8 + 0.5) / 9
    tied = np.array([0.0, 1.0, 1.0, 2.0, 0.0, 3.0])
    assert abs(roc_auc(tied, y) - 8.5 / 9) < 1e-12
    assert roc_auc(np.ones(3), np.ones(3, bool)) is None


def test_auc_and_roc_curve_agree_with_scikit_learn():
    sklearn_metrics = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(4)
    y = rng.random(3000) < 0.1
    s = np.round(rng.normal(size=3000) + 0.8 * y, 1)  # rounded: many ties
    assert abs(roc_auc(s, y) - sklearn_metrics.roc_auc_score(y, s)) < 1e-12
    fpr, tpr = roc_curve(s, y)
    assert abs(np.trapezoid(tpr, fpr) - roc_auc(s, y)) < 1e-12
    ref_fpr, ref_tpr, _ = sklearn_metrics.roc_curve(y, s, drop_intermediate=False)
    assert np.allclose(fpr, ref_fpr) and np.allclose(tpr, ref_tpr)


def test_episode_intervals_count_flag_episodes_at_every_threshold():
    rng = np.random.default_rng(1)
    for _ in range(50):
        n = int(rng.integers(1, 400))
        t = np.cumsum(rng.uniform(0.01, 0.7, n))
        s = np.round(rng.normal(size=n), 1)
        lo, hi = episode_intervals(t, s, merge_gap_s=1.0)
        taus = np.r_[-np.inf, np.unique(s), np.unique(s) - 0.05, 10.0]
        assert [flag_episodes(t, s > tau) for tau in taus] == list(episodes_at(lo, hi, taus))


def test_trailing_max_between_against_a_loop():
    rng = np.random.default_rng(2)
    x = rng.normal(size=257)
    start = rng.integers(0, 257, 500)
    stop = np.minimum(start + rng.integers(0, 90, 500), 257)
    ref = [x[a:b].max() if b > a else -np.inf for a, b in zip(start, stop, strict=True)]
    assert np.array_equal(trailing_max_between(x, start, stop), ref)
    x[[3, 100]], x[200] = np.nan, np.inf  # a NaN in a range makes its max NaN, as max() does
    ref = [x[a:b].max() if b > a else -np.inf for a, b in zip(start, stop, strict=True)]
    assert np.array_equal(trailing_max_between(x, start, stop), ref, equal_nan=True)
    for n in (1, 2, 3, 4, 5, 8, 9):  # every table size around a power of two, every range
        y = rng.normal(size=n)
        a, b = np.triu_indices(n + 1)
        ref = [y[i:j].max() if j > i else -np.inf for i, j in zip(a, b, strict=True)]
        assert np.array_equal(trailing_max_between(y, a, b), ref)


def test_threshold_for_budget_is_the_lowest_that_stays_within_it():
    rng = np.random.default_rng(3)
    t = np.arange(0, 3600, 0.1)  # one hour
    s = rng.normal(size=t.size) ** 2
    lo, hi = episode_intervals(t, s)
    for budget in (0.5, 3.0, 20.0):
        tau, fa = threshold_for_budget(lo, hi, 1.0, budget)
        grid = np.unique(s)
        above = grid[grid >= tau]
        assert (episodes_at(lo, hi, above) <= budget).all()
        assert fa == episodes_at(lo, hi, [tau])[0] <= budget
        below = grid[grid < tau]
        assert below.size and episodes_at(lo, hi, below[-1:])[0] > budget  # lowest such
    with pytest.raises(ValueError, match=">= 0"):
        threshold_for_budget(lo, hi, 1.0, -1.0)


def test_detection_curve_by_hand():
    # three events with peaks 3, 2, 1; twin windows peak 0.5, 2.5, 0; clean frames: one hour
    # with one episode at score 1.5 and one at 2.2
    t = np.arange(0, 3600, 1.0)
    clean = np.zeros(t.size)
    clean[100], clean[2000] = 1.5, 2.2
    lo, hi = episode_intervals(t, clean)
    curve = detection_curve(np.array([3.0, 2.0, 1.0]), np.array([0.5, 2.5, 0.0]), lo, hi, 1.0)
    assert isinstance(curve, DetectionCurve)
    assert curve.detection.tolist() == [0, 1 / 3, 2 / 3, 1]
    assert curve.fa_per_hour.tolist() == [0, 0, 1, 2]
    assert curve.chance.tolist() == [0, 0, 1 / 3, 1 / 3]
    det, chance, tau = curve.at_budget(1.0)
    assert (det, chance) == (2 / 3, 1 / 3) and 1.9 < tau < 2.0
    # best detection: 1/3 on [0, 1), 2/3 on [1, 2), 1 from 2 on: mean over [0, 3] = 2/3
    assert abs(curve.area(3.0) - 2 / 3) < 1e-12
    assert abs(curve.area(1.0) - 1 / 3) < 1e-12


def test_window_peaks_respect_the_scored_mask():
    t = np.arange(10.0)
    s = np.arange(10.0)
    scored = t >= 3
    assert window_peaks(t, s, scored, [(0, 2), (2, 5), (8, 20)]).tolist() == [-np.inf, 5, 9]
