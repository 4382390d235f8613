"""Neutral Markdown-table and figure helpers shared by the report writers
(``scenarios.benchmark_report``, ``scenarios.sweep_report``): a table's header rows, number
cells, and a Matplotlib figure as PNG bytes."""

from __future__ import annotations

import io
import math


def table_head(head: list[str]) -> list[str]:
    """A Markdown table's header row and its separator."""
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]


def number(x: float | None, fmt: str = "{:.3f}", missing: str = "—") -> str:
    """``x`` formatted by ``fmt``, ``missing`` for None or NaN."""
    return missing if x is None or (isinstance(x, float) and math.isnan(x)) else fmt.format(x)


def mean_se_cell(m: float, se: float) -> str:
    """``"mean ± se"`` (one decimal), the mean alone without a standard error, — without a
    mean."""
    if math.isnan(m):
        return "—"
    return f"{m:.1f} ± {se:.1f}" if not math.isnan(se) else f"{m:.1f}"


def figure_png(fig, dpi: int = 110) -> bytes:
    """``fig`` as PNG bytes; the figure is closed."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()
