"""sim.sensor_stream: the per-packet affine decomposition reproduces the batch BNO055."""

from __future__ import annotations

import numpy as np
import pytest

from sim.bno055 import PRESET_NAMES, preset
from sim.recording import record
from sim.seeding import stream
from sim.sensor_stream import affine_sensor, link_rate_hz, site_field
from sim.trial import TrialKey, simulate_trial

COLUMNS = [f"{g}_{a}" for g in ("acc", "gyr", "mag") for a in "xyz"]


@pytest.fixture(scope="module")
def trial():
    return simulate_trial(TrialKey("p3", "fast", seed=11, trial=2, perturb=True))


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_streamed_samples_equal_the_recording(trial, name):
    key = trial.key
    sensor = affine_sensor(trial.truth.t, preset(name),
                           lambda: stream(key.seed_sequence(), "sensor"))
    rec = record(trial, name).frame
    np.testing.assert_array_equal(sensor.t_receive, rec["t"].to_numpy())
    truth = trial.truth
    mag_site = site_field(sensor.config, truth.quat_ws[sensor.mag_truth_index],
                          truth.pos_w[sensor.mag_truth_index])
    got = np.array([np.concatenate(sensor.sample(j, truth.acc[i], truth.gyr[i], mag_site[j]))
                    for j, i in enumerate(sensor.truth_index)])
    want = rec[COLUMNS].to_numpy()
    if preset(name).output.quantise:
        np.testing.assert_array_equal(got, want)  # bit for bit
    else:  # no register rounding: equal to the reconstruction's floating-point error
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    # the streamed sample j only needs the truth up to its measuring instant
    assert np.all(sensor.t_receive >= truth.t[sensor.truth_index] - 0.5 * (truth.t[1]))


def test_link_rates():
    assert link_rate_hz(preset("bno055")) == 100.0
    assert link_rate_hz(preset("paper-link")) == pytest.approx(12.0)
