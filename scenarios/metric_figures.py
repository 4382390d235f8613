"""Figures of the threshold-free metrics: ``roc.png`` and ``events_vs_false_alarms.png``.

Input: detector -> constraint -> :class:`scenarios.evaluation.PooledScore` (as made by
``scenarios.benchmark.threshold_free`` and ``scenarios.sweep_report``). A calibrated form shares
its detector's curve, so curves are drawn once per score and every operating point (Table I,
published or calibrated threshold) is marked on it.
"""

from __future__ import annotations

import dataclasses
import io

import numpy as np

from scenarios.evaluation import CALIBRATED_SUFFIX, CONSTRAINTS, PooledScore
from scenarios.report_tables import fixed_margins

TITLES = {"orientation": "orientation", "velocity": "angular velocity"}
MAX_POINTS = 2000
"""Points drawn per ROC curve (evenly thinned; the AUC is computed on all of them)."""


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def _thin(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if x.size <= MAX_POINTS:
        return x, y
    idx = np.unique(np.r_[np.linspace(0, x.size - 1, MAX_POINTS).astype(int), x.size - 1])
    return x[idx], y[idx]


def figure_curves(pooled: dict[str, dict[str, PooledScore]]
                  ) -> dict[str, dict[str, PooledScore]]:
    """``pooled`` with each ROC curve thinned as :func:`curve_figures` draws it (what the
    figures need, small enough to hand to another process; the same figures)."""
    return {det: {q: dataclasses.replace(p, roc=None if p.roc is None else _thin(*p.roc))
                  for q, p in per_q.items()} for det, per_q in pooled.items()}


def curve_figures(pooled: dict[str, dict[str, PooledScore]], budget: float,
                  fa_axis_factor: float = 8.0) -> dict[str, bytes]:
    """``roc.png`` (frame ROC per constraint) and ``events_vs_false_alarms.png`` (stumbles
    detected against false alarms per hour, the twin's chance level dashed, the budget dotted;
    x axis up to ``fa_axis_factor`` x ``budget``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bases = [d for d in pooled if CALIBRATED_SUFFIX not in d]
    colours = {d: f"C{i % 10}" for i, d in enumerate(bases)}

    def colour(det: str) -> str:
        return colours.get(det.replace(CALIBRATED_SUFFIX, ""), "k")

    def both(key: str, det: str) -> str:
        v = [pooled[det][q].metrics[key] for q in CONSTRAINTS]
        return ", ".join(f"{sym} " + ("n/a" if x is None else f"{x:.2f}")
                         for sym, x in zip(("θ", "ω"), v, strict=True))

    legend_rows = (len(bases) + 1) // 2

    def figure(title: str):
        height = 4.2 + 0.22 * legend_rows
        fig, axes = plt.subplots(1, 2, figsize=(11, height), sharey=True)
        fig.suptitle(title, fontsize=10, y=1 - 0.06 / height, va="top")
        # margins in inches: tick labels and axis label; two title lines and the axes' titles;
        # below, the legend's rows
        fixed_margins(fig, left=0.55, right=0.15, bottom=0.62 + 0.16 * legend_rows,
                      top=0.75, wspace=0.35)
        return fig, axes

    def legend(fig, axes) -> None:
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=2,
                   fontsize=7)

    figs: dict[str, bytes] = {}
    fig, axes = figure("Frame ROC of each score against the twin labels\n"
                       "dots / squares: Table I or published / calibrated thresholds")
    for ax, q in zip(axes, CONSTRAINTS, strict=True):
        ax.plot([0, 1], [0, 1], "k:", lw=0.8)
        for det in bases:
            p = pooled[det][q]
            if p.roc is None:
                ax.plot([], [], color=colour(det), label=f"{det} (AUC {both('auc', det)})")
                continue
            x, y = _thin(*p.roc)
            ax.plot(x, y, color=colour(det), label=f"{det} (AUC {both('auc', det)})")
        for det, per_q in pooled.items():
            m = per_q[q].metrics
            if m["sensitivity"] is None or m["specificity"] is None:
                continue
            ax.plot(1 - m["specificity"], m["sensitivity"],
                    "s" if CALIBRATED_SUFFIX in det else "o", color=colour(det), ms=6,
                    mfc="none" if CALIBRATED_SUFFIX in det else colour(det))
        if all(pooled[d][q].roc is None for d in bases):
            ax.text(0.5, 0.5, "no unsafe frame scored", ha="center", transform=ax.transAxes)
        ax.set_xlabel("1 − specificity (scored frames)")
        ax.set_title(TITLES[q])
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.01)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("sensitivity")
    legend(fig, axes)
    figs["roc.png"] = _png(fig)

    xmax = fa_axis_factor * budget
    fig, axes = figure(f"Stumbles detected against false alarms as the threshold moves\n"
                       f"dashed: the twins' chance level; dotted: the budget, {budget:g} / h; "
                       f"dots / squares: Table I or published / calibrated thresholds")
    for ax, q in zip(axes, CONSTRAINTS, strict=True):
        for det in bases:
            p = pooled[det][q]
            label = f"{det} (area to budget {both('area_to_budget', det)})"
            if p.curve is None:
                ax.plot([], [], color=colour(det), label=label)
                continue
            c = p.curve
            order = np.argsort(c.fa_per_hour, kind="stable")
            fa = c.fa_per_hour[order]
            det_rate = np.maximum.accumulate(c.detection[order])
            chance = np.maximum.accumulate(c.chance[order])
            ax.step(fa, det_rate, where="post", color=colour(det), label=label)
            ax.step(fa, chance, where="post", color=colour(det), ls="--", lw=0.8)
        for det, per_q in pooled.items():
            m = per_q[q].metrics
            if m["fa_per_hour"] is None or m["event_detection_rate"] is None:
                continue
            ax.plot(min(m["fa_per_hour"], xmax), m["event_detection_rate"],
                    "s" if CALIBRATED_SUFFIX in det else "o", color=colour(det), ms=6,
                    mfc="none" if CALIBRATED_SUFFIX in det else colour(det), clip_on=False)
        ax.axvline(budget, color="k", ls=":", lw=1)
        ax.set_xlim(0, xmax)
        ax.set_ylim(0, 1.01)
        ax.set_xlabel("false alarms per clean hour (points beyond the axis drawn at its edge)")
        ax.set_title(TITLES[q])
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("share of stumbles detected")
    legend(fig, axes)
    figs["events_vs_false_alarms.png"] = _png(fig)
    return figs
