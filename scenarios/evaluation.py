"""Scoring one trial: a detector's flags against the recording's twin labels (DESIGN.md section 5).

The one place where "success" is computed, for ``scenarios.run``, ``benchmark`` and ``sweep``
alike, so that their numbers agree by construction::

    flags, scored = psm_flags(psm_frame)                       # from PSM.run's output
    score = score_trial(recording.frame, recording.metadata, flags, scored, detector="psm")
    score.summary()                                            # summary.json keys
    score.rows()                                               # one tidy row per constraint

Per constraint q (``orientation``: ``level_theta`` vs ``unsafe_orientation``; ``velocity``:
``level_omega`` vs ``unsafe_velocity``) a frame is flagged when level_q is medium or low, and
correct when flagged == unsafe_q; frames are scored once the PSM's error window has filled
(``warmup`` False). A stumble is *detected* when either constraint flags a scored frame between
its onset and its end plus ``grace_s``; latency is from the onset to that first flag. False alarms
per hour are counted on unperturbed trials only (no stumble, so every flagged episode is false).
Threshold baselines give one flag for both constraints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from psm.metrics import FrameScores, detect_events, false_alarms_per_hour, frame_scores

CONSTRAINTS: dict[str, tuple[str, str]] = {
    "orientation": ("level_theta", "unsafe_orientation"),
    "velocity": ("level_omega", "unsafe_velocity"),
}
"""constraint -> (PSM level column, label column)."""

EVENT_GRACE_S: float = 1.0
"""s after a stumble's end during which a flag still counts as detecting it."""


def psm_flags(psm_frame: pd.DataFrame) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Per-constraint flags (level medium or low) and the scored mask (error window filled)."""
    flags = {}
    for q, (level_col, _) in CONSTRAINTS.items():
        level = psm_frame[level_col]
        codes = level.cat.codes.to_numpy() if isinstance(level.dtype, pd.CategoricalDtype) \
            else np.asarray(level)
        flags[q] = codes >= 1
    return flags, ~psm_frame["warmup"].to_numpy(dtype=bool)


def same_flags(flagged: np.ndarray) -> dict[str, np.ndarray]:
    """A single-signal detector's flags for every constraint (threshold baselines)."""
    return {q: flagged for q in CONSTRAINTS}


@dataclass(frozen=True)
class EventResult:
    kind: str
    onset_s: float
    duration_s: float
    detected: bool
    latency_s: float | None


@dataclass(frozen=True)
class TrialScore:
    """A detector's scores on one trial."""

    detector: str
    key: dict
    duration_s: float
    perturbed: bool
    frames: dict[str, FrameScores]
    events: tuple[EventResult, ...]
    false_alarms_per_hour: float | None

    def summary(self) -> dict:
        """The ``summary.json`` keys of issue 5 (percentages in %, rates as fractions)."""
        out: dict = {}
        for q, s in self.frames.items():
            out[f"success_{q}"] = s.success_percent
            out[f"sensitivity_{q}"] = s.sensitivity
            out[f"specificity_{q}"] = s.specificity
            out[f"balanced_accuracy_{q}"] = s.balanced_accuracy
        latencies = [e.latency_s for e in self.events if e.latency_s is not None]
        out["events"] = [e.__dict__ for e in self.events]
        out["detected_events"] = sum(e.detected for e in self.events)
        out["latency_s"] = float(np.median(latencies)) if latencies else None
        out["false_alarms_per_hour"] = self.false_alarms_per_hour
        return out

    def rows(self) -> list[dict]:
        """One tidy row per constraint (for ``results.csv``)."""
        rows = []
        for q, s in self.frames.items():
            row = {"detector": self.detector, **self.key, "constraint": q,
                   "duration_s": self.duration_s, **s.as_dict(),
                   "n_events": len(self.events),
                   "detected_events": sum(e.detected for e in self.events),
                   "event_kinds": ";".join(e.kind for e in self.events),
                   "events_detected": ";".join(str(int(e.detected)) for e in self.events),
                   "latency_s": ";".join("" if e.latency_s is None else f"{e.latency_s:.3f}"
                                         for e in self.events),
                   "false_alarms_per_hour": self.false_alarms_per_hour}
            rows.append(row)
        return rows


def score_trial(frame: pd.DataFrame, metadata: dict, flags: dict[str, np.ndarray],
                scored: np.ndarray, *, detector: str, grace_s: float = EVENT_GRACE_S
                ) -> TrialScore:
    """Score ``flags`` (per constraint, (N,) bool) on the recording ``frame`` / ``metadata``.

    ``scored`` (N,) bool marks the frames that count. Raises ``ValueError`` on a length mismatch
    or when no frame is scored.
    """
    n = len(frame)
    for q, f in flags.items():
        if len(f) != n:
            raise ValueError(f"flags[{q!r}] has {len(f)} frames, the recording {n}")
    if len(scored) != n:
        raise ValueError(f"scored has {len(scored)} frames, the recording {n}")
    t = frame["t"].to_numpy()
    frames = {q: frame_scores(flags[q], frame[label].to_numpy(dtype=bool), scored)
              for q, (_, label) in CONSTRAINTS.items()}
    perturbations = metadata.get("perturbations", [])
    any_flag = np.logical_or.reduce([flags[q] for q in CONSTRAINTS])
    found = detect_events(t, any_flag, scored,
                          [(p["kind"], p["onset_s"], p["duration_s"]) for p in perturbations],
                          grace_s=grace_s)
    events = tuple(EventResult(p["kind"], float(p["onset_s"]), float(p["duration_s"]),
                               e.detected, e.latency_s)
                   for p, e in zip(perturbations, found, strict=True))
    fah = None if perturbations else false_alarms_per_hour(t, any_flag, scored)
    key = metadata.get("key", {})
    return TrialScore(detector=detector, key=dict(key), duration_s=float(t[-1] - t[0]),
                      perturbed=bool(perturbations), frames=frames, events=events,
                      false_alarms_per_hour=fah)
