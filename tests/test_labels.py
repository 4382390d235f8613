"""Twin labels (sim.labels) on hand-made truths whose departures are known exactly."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sim.labels import (
    LabelConfig,
    no_labels,
    orientation_departure,
    twin_labels,
    velocity_departure,
)
from sim.truth import ImuTruth

DT = 0.002


@dataclass(frozen=True)
class Window:
    onset_s: float
    duration_s: float


def truth_from_angles(t: np.ndarray, roll: np.ndarray, yaw_rate: float = 0.0) -> ImuTruth:
    """A trunk rolling by ``roll(t)`` (rad) about its own x axis while the whole frame turns at
    ``yaw_rate`` (rad/s) about world z; gyro = the body-frame angular velocity, exactly."""
    yaw = yaw_rate * t
    rot = Rotation.from_euler("ZX", np.column_stack([yaw, roll]))
    roll_rate = np.gradient(roll, t)
    # omega_body = Rx(roll)^T [0, 0, yaw_rate] + [roll_rate, 0, 0]
    gyr = np.column_stack([roll_rate, yaw_rate * np.sin(roll), yaw_rate * np.cos(roll)])
    n = t.shape[0]
    return ImuTruth(t=t, quat_ws=rot.as_quat(scalar_first=True), gyr=gyr,
                    acc=np.tile([0.0, 0.0, 9.81], (n, 1)), pos_w=np.zeros((n, 3)))


def ramp(t: np.ndarray, t0: float, t1: float, amplitude: float) -> np.ndarray:
    return amplitude * np.clip((t - t0) / (t1 - t0), 0.0, 1.0)


T = np.arange(0, 4.0, DT)
TWIN = truth_from_angles(T, np.zeros_like(T), yaw_rate=0.5)


def test_departure_is_the_relative_rotation_and_world_rate_difference():
    roll = ramp(T, 1.0, 2.0, np.radians(30.0))
    truth = truth_from_angles(T, roll, yaw_rate=0.5)
    d_theta = orientation_departure(truth.quat_ws, TWIN.quat_ws)
    np.testing.assert_allclose(d_theta, roll, atol=1e-9)
    d_omega = velocity_departure(truth, TWIN)
    # In the world frame the yaw rate cancels; what remains is the roll rate.
    inside = (T > 1.01) & (T < 1.99)
    np.testing.assert_allclose(d_omega[inside], np.radians(30.0), rtol=1e-6)
    assert np.all(d_omega[T < 0.99] < 1e-12)


def test_orientation_label_is_the_threshold_crossing_extended_back_to_the_onset():
    # (the step back at 3 s is a huge rate: keep the velocity label out of this test)
    cfg = LabelConfig(orientation_departure_rad=np.radians(15.0), velocity_departure_rad_s=1e3)
    roll = ramp(T, 1.0, 2.0, np.radians(30.0)) * (T < 3.0)
    truth = truth_from_angles(T, roll, yaw_rate=0.5)
    labels = twin_labels(truth, TWIN, [Window(1.0, 2.0)], cfg)
    unsafe = labels.unsafe_orientation
    # crossing at t = 1.5 s, extended back to the onset at 1.0 s; ends where the roll drops
    assert T[unsafe][0] == pytest.approx(1.0)
    assert T[unsafe][-1] == pytest.approx(3.0 - DT)
    assert not labels.unsafe_velocity.any()
    np.testing.assert_array_equal(labels.unsafe, unsafe)
    without = twin_labels(truth, TWIN, [Window(1.0, 2.0)],
                          LabelConfig(orientation_departure_rad=np.radians(15.0),
                                      velocity_departure_rad_s=1e3, extend_to_onset=False))
    assert T[without.unsafe_orientation][0] == pytest.approx(1.5 + DT, abs=DT)


def test_departure_outside_every_window_is_not_extended():
    cfg = LabelConfig()
    roll = ramp(T, 2.0, 2.5, np.radians(40.0))  # fast: 1.4 rad/s
    truth = truth_from_angles(T, roll)
    twin = truth_from_angles(T, np.zeros_like(T))
    labels = twin_labels(truth, twin, [Window(0.5, 1.0)], cfg)
    first_o = T[labels.unsafe_orientation][0]
    first_v = T[labels.unsafe_velocity][0]
    assert first_o == pytest.approx(2.0 + 0.5 * 15 / 40, abs=2 * DT)
    assert first_v == pytest.approx(2.0, abs=2 * DT)


def test_velocity_label_from_rate_departure():
    cfg = LabelConfig(orientation_departure_rad=np.radians(60.0), velocity_departure_rad_s=1.0)
    roll = ramp(T, 1.0, 1.3, np.radians(25.0))  # 1.45 rad/s for 0.3 s
    truth = truth_from_angles(T, roll)
    twin = truth_from_angles(T, np.zeros_like(T))
    labels = twin_labels(truth, twin, [Window(0.9, 1.0)], cfg)
    unsafe = labels.unsafe_velocity
    assert not labels.unsafe_orientation.any()
    assert T[unsafe][0] == pytest.approx(0.9, abs=DT)  # extended back to the onset
    assert T[unsafe][-1] == pytest.approx(1.3, abs=2 * DT)


def test_identical_runs_have_no_unsafe_frames():
    labels = twin_labels(TWIN, TWIN, [Window(1.0, 1.0)], LabelConfig())
    assert not labels.unsafe.any()
    assert np.all(labels.orientation_departure_rad < 1e-7)
    empty = no_labels(len(TWIN))
    assert len(empty) == len(TWIN) and not empty.unsafe.any()


def test_time_bases_must_agree():
    short = truth_from_angles(T[:-10], np.zeros(T.shape[0] - 10))
    with pytest.raises(ValueError, match="time base"):
        twin_labels(short, TWIN, [], LabelConfig())


@pytest.mark.parametrize("field", ["orientation_departure_rad", "velocity_departure_rad_s"])
def test_label_config_rejects_non_positive_thresholds(field):
    with pytest.raises(ValueError, match=field):
        LabelConfig(**{field: 0.0})
