"""A simulated Bosch BNO055 (raw accelerometer, gyroscope and magnetometer, NDOF rates) on the
chest, its magnetic environment and the link to the host.

    samples = simulate(truth, preset("bno055"), rng)   # -> SensorSamples
    samples.to_frame()                                  # t, acc_x .. mag_z (SI)
"""

import importlib

_EXPORTS = {
    "AccelerometerConfig": ".config",
    "ClockConfig": ".config",
    "GyroscopeConfig": ".config",
    "InertialErrors": ".config",
    "IronDipole": ".config",
    "LinkConfig": ".config",
    "MagneticEnvironmentConfig": ".config",
    "MagnetometerConfig": ".config",
    "MountingConfig": ".config",
    "OutputConfig": ".config",
    "SensorConfig": ".config",
    "TemperatureConfig": ".config",
    "config_from_dict": ".config",
    "config_to_dict": ".config",
    "field_at": ".magnetic",
    "geomagnetic_field_enu": ".magnetic",
    "room_iron": ".magnetic",
    "FRAME_COLUMNS": ".device",
    "SensorSamples": ".device",
    "simulate": ".device",
    "PRESET_NAMES": ".presets",
    "preset": ".presets",
    "RegisterSamples": ".units",
    "from_device_units": ".units",
    "register_lsb": ".units",
    "to_device_units": ".units",
}
"""Public names and their modules, imported on first use (PEP 562): ``PRESET_NAMES`` for a
command's ``--help`` does not import SciPy's signal processing or the sensor pipeline."""


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sim.bno055' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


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
