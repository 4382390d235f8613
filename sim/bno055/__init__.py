"""A simulated Bosch BNO055 (raw accelerometer, gyroscope and magnetometer, NDOF rates) on the
chest, its magnetic environment and the link to the host.

    samples = simulate(truth, preset("bno055"), rng)   # -> SensorSamples
    samples.to_frame()                                  # t, acc_x .. mag_z (SI)
"""

from .config import (
    AccelerometerConfig,
    ClockConfig,
    GyroscopeConfig,
    InertialErrors,
    IronDipole,
    LinkConfig,
    MagneticEnvironmentConfig,
    MagnetometerConfig,
    MountingConfig,
    OutputConfig,
    SensorConfig,
    TemperatureConfig,
    config_from_dict,
    config_to_dict,
)
from .magnetic import field_at, geomagnetic_field_enu, room_iron
from .pipeline import FRAME_COLUMNS, SensorSamples, simulate
from .presets import PRESET_NAMES, preset
from .units import RegisterSamples, from_device_units, register_lsb, to_device_units

__all__ = [
    "FRAME_COLUMNS",
    "PRESET_NAMES",
    "AccelerometerConfig",
    "ClockConfig",
    "GyroscopeConfig",
    "InertialErrors",
    "IronDipole",
    "LinkConfig",
    "MagneticEnvironmentConfig",
    "MagnetometerConfig",
    "MountingConfig",
    "OutputConfig",
    "RegisterSamples",
    "SensorConfig",
    "SensorSamples",
    "TemperatureConfig",
    "config_from_dict",
    "config_to_dict",
    "field_at",
    "from_device_units",
    "geomagnetic_field_enu",
    "preset",
    "register_lsb",
    "room_iron",
    "simulate",
    "to_device_units",
]
