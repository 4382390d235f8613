"""sim.sensor_stream: the per-packet affine decomposition reproduces the batch BNO055."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim.bno055 import PRESET_NAMES, field_at, preset, simulate
from sim.bno055.config import TemperatureConfig
from sim.bno055.magnetic import field_at_point
from sim.recording import record
from sim.seeding import stream
from sim.sensor_stream import affine_sensor, link_rate_hz, site_field, site_field_at
from sim.trial import TrialKey, simulate_trial

COLUMNS = [f"{g}_{a}" for g in ("acc", "gyr", "mag") for a in "xyz"]


@pytest.fixture(scope="module")
def trial():
    return simulate_trial(TrialKey("p3", "fast", seed=11, trial=2, perturb=True))


def streamed(sensor, truth, *, per_point: bool) -> np.ndarray:
    """Every packet of ``sensor`` evaluated on the finished ``truth``, the field per point
    (``site_field_at``, as the env does) or for all points at once (``site_field``)."""
    h = sensor.mag_truth_index
    if per_point:
        mag_site = np.array([site_field_at(sensor.config, truth.quat_ws[k], truth.pos_w[k])
                             for k in h])
    else:
        mag_site = site_field(sensor.config, truth.quat_ws[h], truth.pos_w[h])
    return np.array([sensor.sample_row(j, truth.acc[i], truth.gyr[i], mag_site[j])
                     for j, i in enumerate(sensor.truth_index)])


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_streamed_samples_equal_the_recording(trial, name):
    key = trial.key
    sensor = affine_sensor(trial.truth.t, preset(name),
                           lambda: stream(key.seed_sequence(), "sensor"))
    rec = record(trial, name).frame
    np.testing.assert_array_equal(sensor.t_receive, rec["t"].to_numpy())
    truth = trial.truth
    want = rec[COLUMNS].to_numpy()
    for per_point in (False, True):
        got = streamed(sensor, truth, per_point=per_point)
        if preset(name).output.quantise:
            np.testing.assert_array_equal(got, want)  # bit for bit
        else:  # no register rounding: equal to the reassociated sums' floating-point error
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    acc, gyr, mag = sensor.sample(0, truth.acc[sensor.truth_index[0]],
                                  truth.gyr[sensor.truth_index[0]], np.zeros(3))
    assert acc.shape == gyr.shape == mag.shape == (3,)
    # the streamed sample j only needs the truth up to its measuring instant
    assert np.all(sensor.t_receive >= truth.t[sensor.truth_index] - 0.5 * (truth.t[1]))


def test_link_rates():
    assert link_rate_hz(preset("bno055")) == 100.0
    assert link_rate_hz(preset("paper-link")) == pytest.approx(12.0)


def test_the_temperature_path_is_streamed_exactly(trial):
    """No preset warms the device up; with the temperature coefficients on (a per-tick scale and
    offset) the streamed packets still equal simulate's."""
    config = dataclasses.replace(preset("bno055-worst"), temperature=TemperatureConfig(
        enabled=True, start_c=15.0, end_c=35.0, time_constant_s=5.0))
    seq = trial.key.seed_sequence()
    sensor = affine_sensor(trial.truth.t, config, lambda: stream(seq, "sensor"))
    batch = simulate(trial.truth, config, stream(seq, "sensor"))
    want = np.concatenate([batch.acc, batch.gyr, batch.mag], axis=1)
    np.testing.assert_array_equal(sensor.t_receive, batch.t)
    np.testing.assert_array_equal(streamed(sensor, trial.truth, per_point=True), want)
    # ... and the scale acts: without it the accelerometer rows differ
    off = affine_sensor(trial.truth.t, preset("bno055-worst"), lambda: stream(seq, "sensor"))
    assert not np.array_equal(off.matrix[:, :3, :3], sensor.matrix[:, :3, :3])


def test_the_one_point_field_is_the_batch_field(trial):
    """field_at_point and site_field_at (Python floats, one point) equal the array functions to
    rounding, outside and inside the iron spheres, at unnormalised quaternions too."""
    config = preset("bno055")
    iron = config.magnetic.iron
    rng = np.random.default_rng(4)  # test points
    points = np.concatenate([trial.truth.pos_w[::50],
                             [np.asarray(d.position_w) + 0.5 * d.radius_m * rng.uniform(-1, 1, 3)
                              for d in iron]])
    want = field_at(config.magnetic, points)
    got = np.array([field_at_point(config.magnetic, *p) for p in points])
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-12)
    quats = trial.truth.quat_ws[::50] * rng.uniform(0.5, 2.0, size=(len(trial.truth.t[::50]), 1))
    pos = trial.truth.pos_w[::50]
    got = np.array([site_field_at(config, q, p) for q, p in zip(quats, pos, strict=True)])
    np.testing.assert_allclose(got, site_field(config, quats, pos), rtol=1e-13, atol=1e-12)
