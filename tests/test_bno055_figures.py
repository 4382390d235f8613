"""The measured-versus-true figure of a recording."""

from __future__ import annotations

import numpy as np
import pytest

from sim.bno055 import preset, simulate
from sim.bno055.synthetic_truth import constant_rotation_truth
from sim.sensor_figures import plot_measured_vs_true


def test_figure_is_written_from_measured_and_true_columns(tmp_path):
    truth = constant_rotation_truth(4.0, (0.3, -0.5, 1.2))
    s = simulate(truth, preset("bno055"), np.random.default_rng(0))
    frame = s.to_frame(with_true_mag=True)
    for i, axis in enumerate("xyz"):
        frame[f"true_acc_{axis}"] = truth.acc[s.truth_index, i]
        frame[f"true_gyr_{axis}"] = truth.gyr[s.truth_index, i]
    path = plot_measured_vs_true(frame, tmp_path / "figs" / "sensor.png", title="test")
    assert path.read_bytes()[:4] == b"\x89PNG"
    assert [p.name for p in path.parent.iterdir()] == ["sensor.png"]


def test_figure_names_a_missing_measured_column(tmp_path):
    s = simulate(constant_rotation_truth(1.0, (0, 0, 1)), preset("ideal"), np.random.default_rng(0))
    frame = s.to_frame().drop(columns=["gyr_y"])
    with pytest.raises(ValueError, match=r"missing column\(s\) \['gyr_y'\]"):
        plot_measured_vs_true(frame, tmp_path / "x.png")
