"""Baseline detectors scored beside the PSM, so that its percentages mean something.

Each baseline is a pure function of a recording's measured columns (``t`` s, ``acc_*`` m/s²,
``gyr_*`` rad/s; sensor z along the trunk) returning one boolean flag per frame. The same flag is
scored against both constraints (orientation and angular velocity), since none of these
detectors distinguishes them.

Published thresholds are used as published; the only choices of ours are how long a detection
stays flagged and the integration window, fixed here once (not tuned on any scored trial):

- ``always_safe``: never flags. The trivial baseline: its success % is the share of safe frames.
- ``bourke_lyons_2008``: Bourke & Lyons, "A threshold-based fall-detection algorithm using a
  bi-axial gyroscope sensor", Med. Eng. Phys. 30 (2008) 84-90: resultant trunk angular velocity
  above 3.1 rad/s together with a trunk-angle change above 0.59 rad. The angle change is the
  magnitude of the integrated roll/pitch rate over the preceding ``angle_window_s``, as the
  authors integrated their bi-axial gyroscope.
- ``bourke_2007_acc``: Bourke, O'Brien & Lyons, "Evaluation of a threshold-based tri-axial
  accelerometer fall detection algorithm", Gait & Posture 26 (2007) 194-199: trunk acceleration
  magnitude above the upper fall threshold 3.52 g or below the lower fall threshold 0.41 g.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

STANDARD_GRAVITY = 9.80665  # m/s²


@dataclass(frozen=True)
class BaselineConfig:
    """Settings shared by the threshold baselines.

    Attributes:
        hold_s: s, a detection stays flagged this long (a fall lasts about 0.75 s from onset to
            impact; 1 s covers it).
        angle_window_s: s, window of the trunk-angle change of Bourke & Lyons.
    """

    hold_s: float = 1.0
    angle_window_s: float = 1.0


def _hold(t: np.ndarray, trigger: np.ndarray, hold_s: float) -> np.ndarray:
    """Extend every triggered frame forward by ``hold_s`` seconds."""
    flagged = np.zeros(t.shape, dtype=bool)
    for i in np.flatnonzero(trigger):
        flagged[i : np.searchsorted(t, t[i] + hold_s, side="right")] = True
    return flagged


def always_safe(rec: pd.DataFrame, cfg: BaselineConfig) -> np.ndarray:
    """Never flags."""
    return np.zeros(len(rec), dtype=bool)


def bourke_lyons_2008(rec: pd.DataFrame, cfg: BaselineConfig) -> np.ndarray:
    """Angular velocity > 3.1 rad/s and trunk-angle change > 0.59 rad (Bourke & Lyons 2008)."""
    t = rec["t"].to_numpy()
    gyr = rec[["gyr_x", "gyr_y", "gyr_z"]].to_numpy()
    speed = np.linalg.norm(gyr, axis=1)
    # Trapezoidal running integral of the roll and pitch rates, differenced over the window.
    dt = np.diff(t, prepend=t[0])
    tilt_rate = gyr[:, :2]
    steps = 0.5 * (tilt_rate + np.vstack([tilt_rate[:1], tilt_rate[:-1]])) * dt[:, None]
    angle = np.cumsum(steps, axis=0)
    start = np.searchsorted(t, t - cfg.angle_window_s, side="left")
    change = np.linalg.norm(angle - angle[start], axis=1)
    return _hold(t, (speed > 3.1) & (change > 0.59), cfg.hold_s)


def bourke_2007_acc(rec: pd.DataFrame, cfg: BaselineConfig) -> np.ndarray:
    """|a| > 3.52 g or |a| < 0.41 g at the trunk (Bourke, O'Brien & Lyons 2007)."""
    t = rec["t"].to_numpy()
    acc = np.linalg.norm(rec[["acc_x", "acc_y", "acc_z"]].to_numpy(), axis=1) / STANDARD_GRAVITY
    return _hold(t, (acc > 3.52) | (acc < 0.41), cfg.hold_s)


BASELINES: dict[str, Callable[[pd.DataFrame, BaselineConfig], np.ndarray]] = {
    "always_safe": always_safe,
    "bourke_lyons_2008": bourke_lyons_2008,
    "bourke_2007_acc": bourke_2007_acc,
}
