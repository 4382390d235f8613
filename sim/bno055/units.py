"""The device-units view: samples as the int16 register counts the BNO055 would output.

DS section 3.6.4: accelerometer 1 m/s² = 100 LSB (or 1 mg = 1 LSB), gyroscope 1 dps = 16 LSB (or
1 rad/s = 900 LSB), magnetometer 1 µT = 16 LSB. For people who replay samples into firmware.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psm.contract import DEG, STANDARD_GRAVITY

from .config import OutputConfig, SensorConfig
from .stages import INT16_MAX, INT16_MIN

_ACC_LSB = {"m/s^2": 100.0, "mg": 1.0 / (1e-3 * STANDARD_GRAVITY)}  # LSB per m/s²
_GYR_LSB = {"dps": 16.0 / DEG, "rps": 900.0}  # LSB per rad/s
MAG_LSB_PER_UT = 16.0


@dataclass(frozen=True)
class RegisterLsb:
    """Register counts per SI unit: ``acc`` per m/s², ``gyr`` per rad/s, ``mag`` per µT."""

    acc: float
    gyr: float
    mag: float


def register_lsb(output: OutputConfig) -> RegisterLsb:
    """Counts per SI unit for the configured unit selection."""
    return RegisterLsb(
        acc=_ACC_LSB[output.acc_unit], gyr=_GYR_LSB[output.gyr_unit], mag=MAG_LSB_PER_UT
    )


@dataclass(frozen=True)
class RegisterSamples:
    """Samples as register counts.

    Attributes:
        t: (M,) s, host receive time.
        acc: (M, 3) int16 ACC_DATA counts.
        gyr: (M, 3) int16 GYR_DATA counts.
        mag: (M, 3) int16 MAG_DATA counts.
    """

    t: np.ndarray
    acc: np.ndarray
    gyr: np.ndarray
    mag: np.ndarray


def to_device_units(samples, config: SensorConfig) -> RegisterSamples:
    """Register counts of ``samples`` (a :class:`~sim.bno055.device.SensorSamples`).

    Raises ``ValueError`` naming the signal when a value does not fit the int16 register (only
    possible with ``output.saturate`` off).
    """
    lsb = register_lsb(config.output)
    out = {}
    for name in ("acc", "gyr", "mag"):
        raw = np.rint(np.asarray(getattr(samples, name)) * getattr(lsb, name))
        if raw.size and (raw.max() > INT16_MAX or raw.min() < INT16_MIN):
            raise ValueError(
                f"{name}: values beyond the int16 register ({INT16_MIN}..{INT16_MAX} LSB); "
                "simulate with output.saturate=True"
            )
        out[name] = raw.astype(np.int16)
    return RegisterSamples(t=np.asarray(samples.t), **out)


def from_device_units(
    registers: RegisterSamples, config: SensorConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SI values (acc m/s², gyr rad/s, mag µT), each (M, 3), of register counts."""
    lsb = register_lsb(config.output)
    return (
        registers.acc.astype(float) / lsb.acc,
        registers.gyr.astype(float) / lsb.gyr,
        registers.mag.astype(float) / lsb.mag,
    )
