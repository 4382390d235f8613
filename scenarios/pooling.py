"""Pooling per-trial scores over many trials: the one library of the benchmark's and the sweep's
aggregate numbers (``scenarios.benchmark``, ``scenarios.sweep_report``).

Every function is a pure function of the tidy score rows (``TrialScore.rows()``: one per trial x
constraint x detector) or of the :class:`~scenarios.evaluation.TrialScore` objects; nothing here
reads or writes a file. Threshold-free pooling of the continuous-score evidence is
``scenarios.evaluation.pool_evidence``. Definitions: docs/benchmark.md.

* :func:`pooled_frame_rates`: sensitivity, specificity and balanced accuracy from the confusion
  counts summed over trials (frames of all trials together), None when undefined;
* :func:`false_alarms_per_clean_hour`: flagged episodes per hour over the unperturbed trials,
  trials weighted by duration;
* :func:`success_table`: mean success % (the paper's Table II number) and its standard error;
* :func:`pooled_metrics`, :func:`event_table`: the benchmark's pooled frame and event tables.
"""

from __future__ import annotations

import math

import pandas as pd

from psm.metrics import pooled_rate_per_hour, pooled_rates
from scenarios.evaluation import TrialScore


def pooled_frame_rates(rows: pd.DataFrame) -> tuple[float | None, float | None, float | None]:
    """(sensitivity, specificity, balanced accuracy) of the confusion counts of ``rows`` summed
    (``psm.metrics.pooled_rates``; None where a class has no scored frame)."""
    return pooled_rates(rows["true_positive"].sum(), rows["true_negative"].sum(),
                        rows["false_positive"].sum(), rows["false_negative"].sum())


def false_alarms_per_clean_hour(clean: pd.DataFrame) -> float | None:
    """False-alarm episodes per hour pooled over the unperturbed trials' rows ``clean``
    (``psm.metrics.pooled_rate_per_hour``: trials weighted by duration)."""
    return pooled_rate_per_hour(clean["false_alarms_per_hour"], clean["duration_s"])


def results_frame(scores: list[TrialScore]) -> pd.DataFrame:
    """The tidy ``results.csv`` rows: one per trial x constraint x detector."""
    return pd.DataFrame([row for s in scores for row in s.rows()])


def mean_se(values: pd.Series) -> tuple[float, float, int]:
    """(mean, standard error of the mean, n) of the non-missing values."""
    v = values.dropna().to_numpy(dtype=float)
    n = v.size
    if n == 0:
        return math.nan, math.nan, 0
    se = float(v.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    return float(v.mean()), se, n


def success_table(df: pd.DataFrame, by: str) -> pd.DataFrame:
    """Mean success % and its standard error per detector x constraint x ``by`` value."""
    out = []
    for (det, q, value), g in df.groupby(["detector", "constraint", by], sort=False):
        m, se, n = mean_se(g["success_percent"])
        out.append({"detector": det, "constraint": q, by: value, "mean": m, "se": se, "n": n})
    return pd.DataFrame(out)


def pooled_metrics(df: pd.DataFrame) -> pd.DataFrame:
    """Per detector x constraint: frame sensitivity / specificity / balanced accuracy pooled over
    every scored frame of every trial, unsafe-frame prevalence, and false alarms per hour on the
    unperturbed trials (episodes per scored hour, trials weighted by duration)."""
    out = []
    for (det, q), g in df.groupby(["detector", "constraint"], sort=False):
        tp, fn = g["true_positive"].sum(), g["false_negative"].sum()
        sens, spec, bal = pooled_frame_rates(g)
        clean = g[~g["perturb"]]
        fah = false_alarms_per_clean_hour(clean)
        out.append({"detector": det, "constraint": q, "frames": int(g["n_scored"].sum()),
                    "unsafe_share": (tp + fn) / g["n_scored"].sum(),
                    **{k: math.nan if v is None else v for k, v in
                       (("sensitivity", sens), ("specificity", spec),
                        ("balanced_accuracy", bal), ("false_alarms_per_hour", fah))},
                    "clean_hours": clean["duration_s"].sum() / 3600.0})
    return pd.DataFrame(out)


def event_table(scores: list[TrialScore], twin_events: list[TrialScore] | None = None
                ) -> pd.DataFrame:
    """Per detector x stumble kind: events, detected share, median latency from onset (s), and
    the share "detected" at the same windows of the unperturbed twin (chance level)."""
    rows = [{"detector": s.detector, "kind": e.kind, "detected": e.detected,
             "latency_s": e.latency_s} for s in scores for e in s.events]
    twin = pd.DataFrame([{"detector": s.detector, "kind": e.kind, "detected": e.detected}
                         for s in twin_events or [] for e in s.events],
                        columns=["detector", "kind", "detected"])
    columns = ["detector", "kind", "events", "detected", "rate", "median_latency_s",
               "twin_rate"]
    if not rows:
        return pd.DataFrame(columns=columns)
    ev = pd.DataFrame(rows)
    out = []
    for (det, kind), g in ev.groupby(["detector", "kind"], sort=False):
        lat = g["latency_s"].dropna()
        t = twin[(twin.detector == det) & (twin.kind == kind)]["detected"]
        out.append({"detector": det, "kind": kind, "events": len(g),
                    "detected": int(g["detected"].sum()), "rate": float(g["detected"].mean()),
                    "median_latency_s": float(lat.median()) if len(lat) else math.nan,
                    "twin_rate": float(t.mean()) if len(t) else math.nan})
    return pd.DataFrame(out, columns=columns)
