"""The simulated BNO055 as one pure function: ``simulate(truth, config, rng) -> SensorSamples``.

The chain, applied at the device's own sample instants:

    truth at the site -> device clock (100 Hz, its own rate error; magnetometer every 5th tick)
      -> mounting misalignment -> scale / cross-axis matrix (temperature-dependent if enabled)
      -> gyroscope g-sensitivity -> turn-on bias (+ temperature offset) -> Gauss-Markov drift
      -> bias random walk -> white noise -> saturation -> quantisation to the register LSB
      -> magnetometer sample-and-hold -> link (stream or 10-15 Hz poll, drops, latency, jitter)

The magnetometer path is: field of the place and the room's iron at the site position, rotated
into the site frame -> mounting -> soft iron -> hard iron -> noise -> saturation -> quantisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from psm.contract import ACC, DEG, GYR, MAG, STANDARD_GRAVITY, T
from sim.truth import ImuTruth

from . import stages
from .config import InertialErrors, SensorConfig
from .magnetic import field_at
from .timing import deliver, device_ticks
from .units import register_lsb

# One random stream per stage, spawned in this fixed order (append only: reordering would change
# every existing recording). A stage that is switched off draws nothing from any other's stream.
# sim.sensor_stream.affine_sensor draws the same stages (same streams, functions and order) to
# stream this chain packet by packet: a change to the chain below must be made there too
# (tests/test_sensor_stream.py compares the two for every preset).
STREAMS: tuple[str, ...] = (
    "clock",
    "mounting",
    "acc.matrix",
    "acc.temp",
    "acc.bias",
    "acc.drift",
    "acc.walk",
    "acc.noise",
    "gyr.matrix",
    "gyr.temp",
    "gyr.bias",
    "gyr.drift",
    "gyr.walk",
    "gyr.noise",
    "gyr.gsens",
    "mag.soft",
    "mag.hard",
    "mag.noise",
    "link.poll",
    "link.drop",
    "link.jitter",
)

FRAME_COLUMNS: tuple[str, ...] = (T, *ACC, *GYR, *MAG)
"""The measured columns of a recording (``psm.contract``)."""


@dataclass(frozen=True)
class SensorSamples:
    """What the host received, one row per delivered packet (a dropped packet is absent).

    Attributes:
        t: (M,) s, host receive time, strictly increasing, in the truth's time base.
        truth_index: (M,) int, index into ``truth.t`` of the instant the sample was measured.
        acc: (M, 3) m/s², measured specific force, device frame.
        gyr: (M, 3) rad/s, measured angular rate, device frame.
        mag: (M, 3) µT, measured field, device frame (held between 20 Hz updates).
        true_mag: (M, 3) µT, the true field at the sensor (geomagnetic plus iron) at the
            sample's instant, in the site (sensor) frame of the truth, for truth columns.
        packets_sent: packets the link carried or lost (received + dropped).
        device_rate_hz: the device's actual accelerometer/gyroscope rate, Hz.
    """

    t: np.ndarray
    truth_index: np.ndarray
    acc: np.ndarray
    gyr: np.ndarray
    mag: np.ndarray
    true_mag: np.ndarray
    packets_sent: int
    device_rate_hz: float

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def to_frame(self, *, with_true_mag: bool = False) -> pd.DataFrame:
        """The recording columns of docs/datasets.md (``t, acc_x .. mag_z``), SI units;
        with ``with_true_mag`` also ``true_mag_x .. true_mag_z`` (µT)."""
        data = {"t": self.t}
        for group in ("acc", "gyr", "mag"):
            values = getattr(self, group)
            for i, axis in enumerate("xyz"):
                data[f"{group}_{axis}"] = values[:, i]
        if with_true_mag:
            for i, axis in enumerate("xyz"):
                data[f"true_mag_{axis}"] = self.true_mag[:, i]
        return pd.DataFrame(data)


def _streams(rng: np.random.Generator) -> dict[str, np.random.Generator]:
    return dict(zip(STREAMS, rng.spawn(len(STREAMS)), strict=True))


def _inertial_errors(
    signal: np.ndarray,
    errors: InertialErrors,
    *,
    rate_hz: float,
    delta_temp_k: np.ndarray | None,
    streams: dict[str, np.random.Generator],
    prefix: str,
    population: str,
) -> np.ndarray:
    """(K, 3) device-frame signal with the per-device and per-sample errors of one sensor."""
    n = signal.shape[0]
    draw = stages.draw_errors
    rng_matrix = streams[f"{prefix}.matrix"]
    matrix = stages.sensitivity_matrix(
        draw(rng_matrix, errors.scale_error_sd, (3,), population=population),
        draw(rng_matrix, errors.cross_axis_sd, (3, 3), population=population),
    )
    out = stages.apply_matrix(signal, matrix)
    if delta_temp_k is not None:
        rng_temp = streams[f"{prefix}.temp"]
        tcs = draw(rng_temp, errors.temp_scale_coeff_sd, (3,), population=population)
        tco = draw(rng_temp, errors.temp_offset_coeff_sd, (3,), population=population)
        out = out * (1.0 + tcs * delta_temp_k[:, None]) + tco * delta_temp_k[:, None]
    out = out + draw(streams[f"{prefix}.bias"], errors.turn_on_bias_sd, (3,), population=population)
    dt = 1.0 / rate_hz
    out = out + stages.gauss_markov(
        streams[f"{prefix}.drift"], n, dt, errors.bias_drift_sd, errors.bias_drift_time_s
    )
    out = out + stages.random_walk(streams[f"{prefix}.walk"], n, dt, errors.bias_random_walk)
    return out + stages.white_noise(
        streams[f"{prefix}.noise"], n, errors.noise_density * np.sqrt(rate_hz)
    )


def _registers(signal: np.ndarray, limits: np.ndarray, lsb: float, config: SensorConfig):
    if config.output.saturate:
        signal = stages.saturate(signal, limits)
    if config.output.quantise:
        signal = stages.quantise(signal, lsb)
    return signal


def simulate(truth: ImuTruth, config: SensorConfig, rng: np.random.Generator) -> SensorSamples:
    """Simulate the BNO055 on ``truth`` and deliver its samples to the host.

    Args:
        truth: the noise-free signals at the chest site (uniform, >= 200 Hz recommended).
        config: the device, mounting, environment and link (see :func:`sim.bno055.preset`).
        rng: the sensor's generator (``sim.seeding.stream(seq, "sensor")``); it is split into one
            sub-stream per stage with ``rng.spawn``.

    Returns:
        The received samples; see :class:`SensorSamples`.
    """
    population = config.population
    streams = _streams(rng)
    ticks = device_ticks(truth.t, config.clock, streams["clock"], population=population)
    idx = ticks.truth_index
    n = idx.shape[0]
    if n == 0:
        raise ValueError(
            f"truth: {truth.t[-1] - truth.t[0]:.4f} s is shorter than one device sample "
            f"({1.0 / config.clock.imu_rate_hz:.4f} s)"
        )
    device_from_site = stages.misalignment_matrix(
        stages.draw_errors(
            streams["mounting"], config.mounting.misalignment_sd, (3,), population=population
        )
    )
    delta_temp = None
    if config.temperature.enabled:
        temp = config.temperature
        delta_temp = (
            stages.warmup_temperature(
                ticks.t - truth.t[0],
                start_c=temp.start_c,
                end_c=temp.end_c,
                time_constant_s=temp.time_constant_s,
            )
            - temp.reference_c
        )
    lsb = register_lsb(config.output)

    acc_device = stages.apply_matrix(truth.acc[idx], device_from_site)
    acc = _inertial_errors(
        acc_device,
        config.accelerometer.errors,
        rate_hz=ticks.rate_hz,
        delta_temp_k=delta_temp,
        streams=streams,
        prefix="acc",
        population=population,
    )
    acc = _registers(
        acc, np.full(3, config.accelerometer.range_g * STANDARD_GRAVITY), lsb.acc, config
    )

    g_sensitivity = stages.draw_errors(
        streams["gyr.gsens"], config.gyroscope.g_sensitivity_sd, (3, 3), population=population
    )
    gyr_device = stages.apply_matrix(truth.gyr[idx], device_from_site)
    gyr = _inertial_errors(
        gyr_device,
        config.gyroscope.errors,
        rate_hz=ticks.rate_hz,
        delta_temp_k=delta_temp,
        streams=streams,
        prefix="gyr",
        population=population,
    ) + stages.apply_matrix(acc_device, g_sensitivity)
    gyr = _registers(gyr, np.full(3, config.gyroscope.range_dps * DEG), lsb.gyr, config)

    site_from_world = Rotation.from_quat(truth.quat_ws[idx], scalar_first=True).inv()
    true_mag = site_from_world.apply(field_at(config.magnetic, truth.pos_w[idx]))
    held, rows = np.unique(ticks.mag_source, return_inverse=True)
    # The magnetometer measures only at its own 20 Hz ticks; the rows between hold that value.
    mag_truth_idx = idx[held]
    mag_true_held = (
        Rotation.from_quat(truth.quat_ws[mag_truth_idx], scalar_first=True)
        .inv()
        .apply(field_at(config.magnetic, truth.pos_w[mag_truth_idx]))
    )
    mcfg = config.magnetometer
    soft = stages.soft_iron_matrix(
        stages.draw_errors(streams["mag.soft"], mcfg.soft_iron_sd, (3, 3), population=population)
    )
    mag = stages.apply_matrix(stages.apply_matrix(mag_true_held, device_from_site), soft)
    mag = mag + stages.draw_errors(
        streams["mag.hard"], mcfg.hard_iron_sd_ut, (3,), population=population
    )
    mag = mag + stages.white_noise(streams["mag.noise"], mag.shape[0], mcfg.noise_sd_ut)
    mag_limits = np.array([mcfg.range_xy_ut, mcfg.range_xy_ut, mcfg.range_z_ut])
    mag = stages.hold(_registers(mag, mag_limits, lsb.mag, config), rows)

    delivery = deliver(ticks.t, config.link, streams)
    sent = delivery.tick
    return SensorSamples(
        t=delivery.t_receive,
        truth_index=idx[sent],
        acc=acc[sent],
        gyr=gyr[sent],
        mag=mag[sent],
        true_mag=true_mag[sent],
        packets_sent=delivery.n_sent,
        device_rate_hz=ticks.rate_hz,
    )
