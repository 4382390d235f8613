"""The simulated BNO055 against its specification."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psm.contract import DEG, STANDARD_GRAVITY
from sim.bno055 import (
    FRAME_COLUMNS,
    PRESET_NAMES,
    LinkConfig,
    config_from_dict,
    config_to_dict,
    from_device_units,
    preset,
    register_lsb,
    simulate,
    to_device_units,
)
from sim.bno055.synthetic_truth import GRAVITY, constant_rotation_truth, static_truth
from sim.bno055.timing import gilbert_losses
from sim.truth import ImuTruth

# The field of Sendai that the default environment must reproduce (WMM2025, epoch 2026.0),
# written out here independently of sim.bno055.magnetic: F, I, D in µT and degrees.
F_UT, INC_DEG, DEC_DEG = 47.987, 52.49, -8.53
B_SENDAI_ENU = F_UT * np.array(
    [
        np.cos(np.radians(INC_DEG)) * np.sin(np.radians(DEC_DEG)),
        np.cos(np.radians(INC_DEG)) * np.cos(np.radians(DEC_DEG)),
        -np.sin(np.radians(INC_DEG)),
    ]
)


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def _no_drift(config):
    """``config`` without slow bias processes, so a short static record is white noise only."""

    def strip(errors):
        return dataclasses.replace(errors, bias_drift_sd=0.0, bias_random_walk=0.0)

    return dataclasses.replace(
        config,
        accelerometer=dataclasses.replace(
            config.accelerometer, errors=strip(config.accelerometer.errors)
        ),
        gyroscope=dataclasses.replace(config.gyroscope, errors=strip(config.gyroscope.errors)),
    )


# --- ideal ------------------------------------------------------------------------------------


def test_ideal_at_rest_reads_g_zero_rate_and_the_field_of_the_place():
    tilt = Rotation.from_euler("xyz", [0.3, -0.2, 1.1])
    for quat in ((1.0, 0.0, 0.0, 0.0), tuple(tilt.as_quat(scalar_first=True))):
        truth = static_truth(5.0, quat_ws=quat)
        s = simulate(truth, preset("ideal"), _rng())
        rot = Rotation.from_quat(quat, scalar_first=True)
        np.testing.assert_allclose(
            s.acc, np.tile(rot.inv().apply([0, 0, GRAVITY]), (len(s), 1)), rtol=0, atol=1e-12
        )
        assert np.all(s.gyr == 0.0)
        np.testing.assert_allclose(
            s.mag, np.tile(rot.inv().apply(B_SENDAI_ENU), (len(s), 1)), rtol=0, atol=1e-3
        )  # 1 nT: the digits of F, I, D above
    s = simulate(static_truth(2.0), preset("ideal"), _rng())
    assert np.all(s.acc[:, 2] == GRAVITY) and np.all(s.acc[:, :2] == 0.0)


@pytest.mark.parametrize("omega", [(0.0, 0.0, 1.0), (0.4, -0.7, 2.5), (-3.0, 0.2, 0.1)])
def test_ideal_reads_any_constant_rate(omega):
    truth = constant_rotation_truth(3.0, omega)
    s = simulate(truth, preset("ideal"), _rng())
    np.testing.assert_allclose(s.gyr, np.tile(omega, (len(s), 1)), rtol=0, atol=1e-15)
    # and its accelerometer follows the rotating gravity exactly at the instant measured
    np.testing.assert_allclose(s.acc, truth.acc[s.truth_index], rtol=0, atol=1e-12)


# --- noise, quantisation, saturation, rates ---------------------------------------------------


def test_bno055_reproduces_the_configured_noise_density_within_10_percent():
    config = _no_drift(preset("bno055"))
    s = simulate(static_truth(120.0), config, _rng(3))
    rate = s.device_rate_hz
    for name, cfg in (("acc", config.accelerometer), ("gyr", config.gyroscope)):
        x = getattr(s, name)
        measured = np.std(x - x.mean(axis=0), axis=0, ddof=1) / np.sqrt(rate)
        np.testing.assert_allclose(measured, cfg.errors.noise_density, rtol=0.10)
    # magnetometer: its configured figure is a per-sample rms at 20 Hz
    updates = s.mag[np.r_[True, np.any(np.diff(s.mag, axis=0) != 0, axis=1)]]
    np.testing.assert_allclose(
        np.std(updates, axis=0, ddof=1), config.magnetometer.noise_sd_ut, rtol=0.10
    )


def test_output_quantisation_equals_the_register_lsb():
    config = preset("bno055")
    s = simulate(static_truth(20.0), config, _rng(4))
    lsb = register_lsb(config.output)
    assert lsb.acc == 100.0 and lsb.mag == 16.0 and lsb.gyr == pytest.approx(16.0 / DEG)
    for name in ("acc", "gyr", "mag"):
        counts = getattr(s, name) * getattr(lsb, name)
        np.testing.assert_allclose(counts, np.rint(counts), rtol=0, atol=1e-9)
        # the finest step between distinct values on an axis is exactly one LSB
        steps = np.diff(np.unique(np.rint(counts[:, 0])))
        assert steps.min() == 1.0


def test_saturation_clips_exactly_at_the_range():
    config = preset("bno055")
    n = 400
    truth = ImuTruth(
        t=np.arange(n) / 200.0,
        quat_ws=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
        gyr=np.tile([40.0, -40.0, 0.0], (n, 1)),  # rad/s, beyond 2000 dps = 34.9 rad/s
        acc=np.tile([6.0 * STANDARD_GRAVITY, -6.0 * STANDARD_GRAVITY, 9.81], (n, 1)),  # > 4 g
        pos_w=np.zeros((n, 3)),
    )
    s = simulate(truth, config, _rng(5))
    acc_limit = np.rint(4.0 * STANDARD_GRAVITY * 100.0) / 100.0  # 4 g on the 0.01 m/s² grid
    assert np.all(s.acc[:, 0] == acc_limit) and np.all(s.acc[:, 1] == -acc_limit)
    gyr_limit = 2000.0 * DEG  # 2000 dps is 32000 LSB: on the grid
    np.testing.assert_array_equal(s.gyr[:, 0], gyr_limit)
    np.testing.assert_array_equal(s.gyr[:, 1], -gyr_limit)
    assert np.all(np.abs(s.acc[:, 2]) < 2.0 * STANDARD_GRAVITY)  # in range: not clipped


def test_magnetometer_updates_at_20_hz_and_holds_in_between():
    config = preset("bno055")
    s = simulate(static_truth(10.0), config, _rng(6))
    changed = np.flatnonzero(np.any(np.diff(s.mag, axis=0) != 0, axis=1)) + 1
    assert np.all(np.diff(changed) % 5 == 0)  # stream link, no drops: on every 5th 100 Hz row
    start = changed[0]
    n_blocks = (len(s) - start) // 5
    blocks = s.mag[start : start + 5 * n_blocks].reshape(n_blocks, 5, 3)
    assert np.all(blocks == blocks[:, :1, :])  # held for the 4 rows in between
    # consecutive updates differ (noise 0.5 µT = 8 LSB: all three axes equal ~ 4e-5 of the time)
    assert np.mean(np.any(np.diff(blocks[:, 0], axis=0) != 0, axis=1)) > 0.99
    duration = s.t[-1] - s.t[0]
    assert n_blocks / duration == pytest.approx(20.0 * s.device_rate_hz / 100.0, rel=0.02)
    # accelerometer and gyroscope update on every row (all three axes repeat by chance < 1 %)
    for name in ("acc", "gyr"):
        assert np.mean(np.any(np.diff(getattr(s, name), axis=0) != 0, axis=1)) > 0.97


def test_device_clock_error_sets_the_output_rate():
    config = dataclasses.replace(
        preset("ideal"),
        population="at_limit",
        clock=dataclasses.replace(preset("ideal").clock, rate_error_sd=0.01),
    )
    s = simulate(static_truth(100.0), config, _rng(7))
    assert s.device_rate_hz in (pytest.approx(99.0), pytest.approx(101.0))
    assert len(s) == pytest.approx(100.0 * s.device_rate_hz, abs=1)


# --- link -------------------------------------------------------------------------------------


def test_paper_link_mean_rate_and_drop_rate_match_the_configuration():
    config = preset("paper-link")
    link = config.link
    s = simulate(static_truth(900.0), config, _rng(8))
    duration = 900.0
    periods = (1 / link.poll_rate_max_hz, 1 / link.poll_rate_min_hz)
    mean_period = np.mean(periods)
    sd_period = (periods[1] - periods[0]) / np.sqrt(12.0)
    n = s.packets_sent
    # sent packets: a renewal process with uniform periods
    assert abs(duration / n - mean_period) < 4 * sd_period / np.sqrt(n)
    # drop fraction: a stationary two-state chain; variance of its mean (Gilbert channel)
    d, burst = link.drop_rate, link.mean_burst_length
    lam = 1.0 - 1.0 / burst - d / (1.0 - d) / burst
    sd_drop = np.sqrt(d * (1 - d) / n * (1 + lam) / (1 - lam))
    measured_drop = 1.0 - len(s) / n
    assert abs(measured_drop - d) < 4 * sd_drop, (measured_drop, sd_drop)
    assert 9.0 < len(s) / duration < 13.0
    assert np.all(np.diff(s.t) > 0)


def test_drops_come_in_bursts_of_the_configured_mean_length():
    lost = gilbert_losses(_rng(9), 400_000, drop_rate=0.05, mean_burst_length=4.0)
    edges = np.diff(np.r_[0, lost.astype(int), 0])
    lengths = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert lengths.mean() == pytest.approx(4.0, rel=0.05)
    assert lost.mean() == pytest.approx(0.05, rel=0.1)


def test_a_dropped_sample_is_absent_never_a_row_of_zeros():
    config = dataclasses.replace(
        preset("bno055"), link=LinkConfig(drop_rate=0.2, mean_burst_length=2.0, jitter_s=0.004)
    )
    s = simulate(static_truth(20.0), config, _rng(10))
    gaps = np.diff(s.truth_index)
    assert gaps.max() > 2 and len(s) < 0.9 * s.packets_sent
    assert not np.any(np.all(s.acc == 0.0, axis=1))
    assert np.all(np.diff(s.t) > 0)
    # the host time stays behind the measurement instant by latency + jitter, never ahead
    truth_t = np.arange(4001) / 200.0
    assert np.all(s.t >= truth_t[s.truth_index] - 0.5 / 200.0)


# --- device units, determinism, stage independence ------------------------------------------


@pytest.mark.parametrize("units", [("m/s^2", "dps"), ("mg", "rps")])
def test_device_units_round_trip_within_one_lsb(units):
    base = preset("bno055")
    for quantise in (True, False):
        output = dataclasses.replace(
            base.output, acc_unit=units[0], gyr_unit=units[1], quantise=quantise
        )
        config = dataclasses.replace(base, output=output)
        s = simulate(constant_rotation_truth(5.0, (0.5, 1.0, -2.0)), config, _rng(11))
        regs = to_device_units(s, config)
        assert regs.acc.dtype == np.int16 and regs.gyr.dtype == np.int16
        acc, gyr, mag = from_device_units(regs, config)
        lsb = register_lsb(output)
        for name, back in (("acc", acc), ("gyr", gyr), ("mag", mag)):
            err = np.abs(back - getattr(s, name)) * getattr(lsb, name)
            assert err.max() <= (1e-9 if quantise else 0.5 + 1e-9)


def test_same_seed_is_bit_identical_and_two_devices_differ():
    truth = static_truth(10.0)
    config = preset("paper-link")
    a = simulate(truth, config, _rng(12))
    b = simulate(truth, config, _rng(12))
    for f in dataclasses.fields(a):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name))
    c = simulate(truth, config, _rng(13))
    # turn-on biases: sd 0.78 m/s² and 1 dps per axis against a noise of the mean of ~0.002
    assert np.abs(a.acc.mean(0) - c.acc.mean(0)).max() > 0.05
    assert np.abs(a.gyr.mean(0) - c.gyr.mean(0)).max() > 0.05 * DEG


def test_switching_a_stage_off_leaves_the_other_stages_numbers_unchanged():
    base = dataclasses.replace(
        preset("bno055"), output=dataclasses.replace(preset("bno055").output, quantise=False)
    )
    quiet = dataclasses.replace(
        base,
        accelerometer=dataclasses.replace(
            base.accelerometer,
            errors=dataclasses.replace(base.accelerometer.errors, noise_density=0.0),
        ),
    )
    truth = static_truth(30.0)
    a = simulate(truth, base, _rng(14))
    b = simulate(truth, quiet, _rng(14))
    np.testing.assert_array_equal(a.gyr, b.gyr)
    np.testing.assert_array_equal(a.mag, b.mag)
    np.testing.assert_array_equal(a.t, b.t)
    diff = a.acc - b.acc  # exactly the accelerometer's white noise
    expected = base.accelerometer.errors.noise_density * np.sqrt(a.device_rate_hz)
    np.testing.assert_allclose(diff.std(axis=0), expected, rtol=0.05)


def test_to_frame_has_the_recording_columns():
    s = simulate(static_truth(2.0), preset("bno055"), _rng(15))
    frame = s.to_frame()
    assert tuple(frame.columns) == FRAME_COLUMNS
    assert len(frame) == len(s)
    assert "true_mag_z" in s.to_frame(with_true_mag=True).columns


# --- configuration ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_presets_round_trip_through_json(name):
    config = preset(name)
    text = json.dumps(config_to_dict(config))
    assert config_from_dict(json.loads(text)) == config


def test_bad_configuration_names_the_field_and_the_allowed_values():
    base = preset("bno055")
    with pytest.raises(ValueError, match=r"accelerometer\.errors\.noise_density"):
        dataclasses.replace(
            base,
            accelerometer=dataclasses.replace(
                base.accelerometer,
                errors=dataclasses.replace(base.accelerometer.errors, noise_density=-1e-3),
            ),
        )
    with pytest.raises(ValueError, match=r"clock\.imu_rate_hz.*\[100\.0\]"):
        dataclasses.replace(base, clock=dataclasses.replace(base.clock, imu_rate_hz=200.0))
    with pytest.raises(ValueError, match=r"clock\.mag_rate_hz.*\[20\.0\]"):
        dataclasses.replace(base, clock=dataclasses.replace(base.clock, mag_rate_hz=30.0))
    with pytest.raises(ValueError, match=r"gyroscope\.range_dps.*2000"):
        dataclasses.replace(base, gyroscope=dataclasses.replace(base.gyroscope, range_dps=300.0))
    with pytest.raises(ValueError, match=r"unknown 'bno056'.*'bno055-worst'"):
        preset("bno056")
    with pytest.raises(ValueError, match=r"link\.drop_rate"):
        LinkConfig(drop_rate=1.0)
    with pytest.raises(ValueError, match=r"sensor\.link: unknown field\(s\) \['drops'\]"):
        data = config_to_dict(base)
        data["link"]["drops"] = 0.1
        config_from_dict(data)
