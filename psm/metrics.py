"""Scoring a detector against ground-truth labels: the paper's success percentage and the rest.

The paper's Table II reports a "success percentage" per safety constraint (orientation, angular
velocity) and speed. As measured here (DESIGN.md section 5, PAPER_NOTES section 4): a frame is
*flagged* when the constraint's level is ``medium`` or ``low``; it is *correct* when flagged equals
the ground-truth label; success % = correct frames / scored frames. Because most frames are safe,
a detector that never flags scores high, so every function here also gives what makes that number
meaningful: sensitivity, specificity, balanced accuracy, event detection and latency, and false
alarms per hour.

All functions are pure functions of arrays: ``t`` (N,) s, boolean (N,) arrays for flags, labels
and the scored mask.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

FLAGGING_LEVELS: frozenset[str] = frozenset({"medium", "low"})


def flagged_from_levels(levels: Sequence[str] | np.ndarray) -> np.ndarray:
    """Boolean (N,) array: True where a level is ``medium`` or ``low`` (the paper's fault flags)."""
    arr = np.asarray(levels, dtype=object)
    return np.isin(arr, list(FLAGGING_LEVELS))


@dataclass(frozen=True)
class FrameScores:
    """Frame-level agreement of a detector with the labels of one constraint.

    ``sensitivity`` is None when no scored frame is unsafe, ``specificity`` when none is safe,
    and ``balanced_accuracy`` when either is undefined: a score that cannot be computed is
    reported as missing, never as 0 or 100.
    """

    n_scored: int
    true_positive: int
    true_negative: int
    false_positive: int
    false_negative: int
    success_percent: float
    sensitivity: float | None
    specificity: float | None
    balanced_accuracy: float | None

    def as_dict(self) -> dict:
        return asdict(self)


def _check_same_length(**arrays: np.ndarray) -> int:
    lengths = {name: len(a) for name, a in arrays.items()}
    if len(set(lengths.values())) != 1:
        raise ValueError(f"arrays must have the same length, got {lengths}")
    return next(iter(lengths.values()))


def frame_scores(flagged: np.ndarray, unsafe: np.ndarray, scored: np.ndarray) -> FrameScores:
    """Confusion counts and rates over the scored frames (Table II's success %).

    Args:
        flagged: (N,) bool, the detector's flag per frame.
        unsafe: (N,) bool, the ground-truth label per frame.
        scored: (N,) bool, which frames count (e.g. after the error window first fills).
    """
    _check_same_length(flagged=flagged, unsafe=unsafe, scored=scored)
    f = np.asarray(flagged, dtype=bool)[np.asarray(scored, dtype=bool)]
    y = np.asarray(unsafe, dtype=bool)[np.asarray(scored, dtype=bool)]
    n = int(f.size)
    if n == 0:
        raise ValueError("no scored frames: the recording is shorter than the PSM's error window")
    tp = int(np.sum(f & y))
    tn = int(np.sum(~f & ~y))
    fp = int(np.sum(f & ~y))
    fn = int(np.sum(~f & y))
    sens = tp / (tp + fn) if tp + fn else None
    spec = tn / (tn + fp) if tn + fp else None
    bal = (sens + spec) / 2 if sens is not None and spec is not None else None
    return FrameScores(
        n_scored=n,
        true_positive=tp,
        true_negative=tn,
        false_positive=fp,
        false_negative=fn,
        success_percent=100.0 * (tp + tn) / n,
        sensitivity=sens,
        specificity=spec,
        balanced_accuracy=bal,
    )


@dataclass(frozen=True)
class EventDetection:
    """Whether one injected event was detected, and how fast.

    Attributes:
        kind: the event's kind (``trip``, ``slip``, ...).
        onset_s: s, when the event was injected.
        detected: any scored frame in [onset, onset + duration + grace] is flagged.
        latency_s: s, first flagged frame in that window minus the onset (None if missed).
    """

    kind: str
    onset_s: float
    detected: bool
    latency_s: float | None


def detect_events(
    t: np.ndarray,
    flagged: np.ndarray,
    scored: np.ndarray,
    events: Sequence[tuple[str, float, float]],
    *,
    grace_s: float = 1.0,
) -> list[EventDetection]:
    """Event-level detection of injected perturbations.

    Args:
        t: (N,) s, frame times.
        flagged: (N,) bool, the detector's flags.
        scored: (N,) bool, frames that count.
        events: (kind, onset_s, duration_s) of each injected event.
        grace_s: s, how long after the event's end a flag still counts as detecting it (a fall
            or a recovery step outlasts the push that caused it).
    """
    _check_same_length(t=t, flagged=flagged, scored=scored)
    if grace_s < 0:
        raise ValueError(f"grace_s must be >= 0, got {grace_s}")
    hits = np.asarray(flagged, dtype=bool) & np.asarray(scored, dtype=bool)
    out = []
    for kind, onset, duration in events:
        window = (t >= onset) & (t <= onset + duration + grace_s) & hits
        idx = np.flatnonzero(window)
        latency = float(t[idx[0]] - onset) if idx.size else None
        out.append(EventDetection(kind, float(onset), bool(idx.size), latency))
    return out


def flag_episodes(t: np.ndarray, flagged: np.ndarray, *, merge_gap_s: float = 1.0) -> int:
    """Number of separate flagged episodes; episodes closer than ``merge_gap_s`` count as one."""
    _check_same_length(t=t, flagged=flagged)
    f = np.asarray(flagged, dtype=bool)
    if not f.any():
        return 0
    starts = np.flatnonzero(f & ~np.concatenate(([False], f[:-1])))
    ends = np.flatnonzero(f & ~np.concatenate((f[1:], [False])))
    gaps = t[starts[1:]] - t[ends[:-1]]
    return int(1 + np.sum(gaps >= merge_gap_s))


def false_alarms_per_hour(
    t: np.ndarray, flagged: np.ndarray, scored: np.ndarray, *, merge_gap_s: float = 1.0
) -> float:
    """Flagged episodes per hour of scored time, for a trial with no unsafe frame."""
    _check_same_length(t=t, flagged=flagged, scored=scored)
    s = np.asarray(scored, dtype=bool)
    if s.sum() < 2:
        raise ValueError("need at least two scored frames to measure false alarms per hour")
    ts = t[s]
    hours = float(ts[-1] - ts[0]) / 3600.0
    return flag_episodes(ts, np.asarray(flagged, dtype=bool)[s], merge_gap_s=merge_gap_s) / hours
