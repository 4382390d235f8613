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
