"""Typed configuration of the simulated BNO055: one frozen dataclass per concern.

Every field is SI (m/s², rad/s, µT, s, rad) unless its name says otherwise, and states where its
value in the ``bno055`` preset comes from. Sources, cited by short name in the field docs:

- **DS**: Bosch Sensortec, *BNO055 data sheet*, BST-BNO055-DS000-14, rev. 1.4 (June 2016).
  Table 0-2 (electrical characteristics of the three sensors), Table 3-14 (fusion output data
  rates), section 3.6.4 (unit selection: 1 m/s² = 100 LSB, 1 dps = 16 LSB, 1 µT = 16 LSB). The
  datasheet states (section 1) that its min/max values are ±3 sigma.
- **BMM150**: Bosch Sensortec, *BMM150 data sheet* (the magnetometer die inside the BNO055),
  noise per operating preset.
- **WMM2025** / **IGRF-14**: the geomagnetic field models (see ``magnetic.py``).
- **assumption**: no datasheet figure exists; the value is an engineering estimate, stated as such.

Per-device quantities (turn-on bias, scale and cross-axis error, g-sensitivity, hard and soft
iron, mounting error, clock error) are drawn once per simulated device. Their ``*_sd`` fields are
a per-axis spread whose meaning depends on :attr:`SensorConfig.population`: with ``"gaussian"``
each error is drawn from N(0, sd²) (we read the datasheet's "typ ±x" as one standard deviation);
with ``"at_limit"`` each error has magnitude exactly ``sd`` and a random sign (a device sitting at
the stated limit, used by ``bno055-worst``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal

# DEG (rad/deg) and STANDARD_GRAVITY (m/s², the g of ranges and of mg and µg figures) are
# psm.contract's; re-exported here for sim.env, which imports them from this module.
from psm.contract import DEG, STANDARD_GRAVITY  # noqa: F401
from psm.typed_json import from_plain

ACC_RANGES_G = (2.0, 4.0, 8.0, 16.0)
GYR_RANGES_DPS = (125.0, 250.0, 500.0, 1000.0, 2000.0)
IMU_RATES_HZ = (100.0,)
MAG_RATES_HZ = (20.0,)
ACC_UNITS = ("m/s^2", "mg")
GYR_UNITS = ("dps", "rps")
POPULATIONS = ("gaussian", "at_limit")
LINK_MODES = ("stream", "poll")


def _check(condition: bool, where: str, message: str) -> None:
    if not condition:
        raise ValueError(f"{where}: {message}")


def _non_negative(obj: Any, prefix: str, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        _check(
            isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0,
            f"{prefix}.{name}",
            f"must be a finite number >= 0, got {value!r}",
        )


def _one_of(obj: Any, prefix: str, name: str, allowed: tuple) -> None:
    value = getattr(obj, name)
    _check(value in allowed, f"{prefix}.{name}", f"must be one of {list(allowed)}, got {value!r}")


@dataclass(frozen=True)
class InertialErrors:
    """Error model shared by the accelerometer and the gyroscope (units of the sensor's signal).

    Attributes:
        noise_density: white measurement noise, signal unit/sqrt(Hz) (m/s²/√Hz or rad/s/√Hz),
            with the Kalibr/IEEE-952 convention that the Allan deviation at tau = 1 s equals it
            (per-sample sd = noise_density * sqrt(rate)).
        scale_error_sd: per-device scale-factor error per axis, fraction (0.01 = 1 %).
        cross_axis_sd: per-device cross-axis coupling (off-diagonal of the sensitivity matrix),
            fraction.
        turn_on_bias_sd: per-device constant offset per axis, signal unit.
        bias_drift_sd: stationary sd of a first-order Gauss-Markov bias (correlated drift, as in
            Gazebo's dynamic bias), signal unit. Produces the Allan "bias instability" bump.
        bias_drift_time_s: correlation time of that Gauss-Markov bias, s.
        bias_random_walk: bias random walk density (Kalibr's random walk), signal unit*/sqrt(s).
        temp_offset_coeff_sd: per-device bias temperature coefficient, signal unit/K.
        temp_scale_coeff_sd: per-device scale temperature coefficient, fraction/K.
    """

    noise_density: float
    scale_error_sd: float = 0.0
    cross_axis_sd: float = 0.0
    turn_on_bias_sd: float = 0.0
    bias_drift_sd: float = 0.0
    bias_drift_time_s: float = 100.0
    bias_random_walk: float = 0.0
    temp_offset_coeff_sd: float = 0.0
    temp_scale_coeff_sd: float = 0.0

    def validate(self, prefix: str) -> None:
        _non_negative(self, prefix, *(f.name for f in dataclasses.fields(self)))
        _check(self.bias_drift_time_s > 0, f"{prefix}.bias_drift_time_s", "must be > 0 s")


@dataclass(frozen=True)
class AccelerometerConfig:
    """The BNO055's accelerometer (a BMA280-class die), specific force in m/s².

    Attributes:
        range_g: full-scale range, g (2, 4, 8 or 16; DS Table 0-2). Fusion modes fix 4 g (DS
            section 3.5, default sensor settings in fusion mode).
        errors: the error model, m/s² based. ``bno055`` preset: noise density 150 µg/√Hz,
            sensitivity tolerance ±1 %, zero-g offset ±80 mg, offset temperature drift ±1 mg/K,
            sensitivity temperature drift ±0.03 %/K (DS Table 0-2); cross-axis 1 % (DS Table 0-2,
            as recalled: see README); bias drift and random walk are assumptions.
    """

    range_g: float = 4.0
    errors: InertialErrors = field(default_factory=lambda: InertialErrors(noise_density=0.0))

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        _one_of(self, "accelerometer", "range_g", ACC_RANGES_G)
        self.errors.validate("accelerometer.errors")


@dataclass(frozen=True)
class GyroscopeConfig:
    """The BNO055's gyroscope (a BMG160-class die), angular rate in rad/s.

    Attributes:
        range_dps: full-scale range, deg/s (125 ... 2000; DS Table 0-2). Fusion modes fix
            2000 dps.
        errors: the error model, rad/s based. ``bno055`` preset: noise density 0.014 dps/√Hz,
            sensitivity tolerance ±1 %, zero-rate offset ±1 dps, offset temperature drift
            ±0.015 dps/K, sensitivity temperature drift ±0.03 %/K (DS Table 0-2); bias drift
            and random walk are assumptions (the datasheet gives no bias instability).
        g_sensitivity_sd: per-device sensitivity of the rate output to specific force, (rad/s)
            per (m/s²), per matrix entry; DS Table 0-2 gives 0.1 dps/g.
    """

    range_dps: float = 2000.0
    errors: InertialErrors = field(default_factory=lambda: InertialErrors(noise_density=0.0))
    g_sensitivity_sd: float = 0.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        _one_of(self, "gyroscope", "range_dps", GYR_RANGES_DPS)
        self.errors.validate("gyroscope.errors")
        _non_negative(self, "gyroscope", "g_sensitivity_sd")


@dataclass(frozen=True)
class MagnetometerConfig:
    """The BNO055's magnetometer (a BMM150 die), flux density in µT.

    Attributes:
        range_xy_ut: full scale of the x and y axes, µT (DS Table 0-2: ±1300 µT).
        range_z_ut: full scale of the z axis, µT (DS Table 0-2: ±2500 µT; the int16 register
            at 16 LSB/µT holds only ±2048 µT, so the output clips there first).
        noise_sd_ut: white noise per 20 Hz sample, µT rms (BMM150 "enhanced regular" preset,
            the fusion-mode default: 0.5 µT; the regular preset is 0.6 µT, low power 1.0 µT).
        hard_iron_sd_ut: per-device constant offset per axis (zero-B offset of the die plus the
            board's magnetised parts), µT (DS Table 0-2: zero-B offset ±40 µT before
            calibration).
        soft_iron_sd: per-device soft-iron distortion, fraction: the symmetric matrix
            I + E, E entries drawn with this spread (assumption: a few percent, typical of
            ellipsoid fits on phones and wearables).
    """

    range_xy_ut: float = 1300.0
    range_z_ut: float = 2500.0
    noise_sd_ut: float = 0.0
    hard_iron_sd_ut: float = 0.0
    soft_iron_sd: float = 0.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        _non_negative(self, "magnetometer", "noise_sd_ut", "hard_iron_sd_ut", "soft_iron_sd")
        for name in ("range_xy_ut", "range_z_ut"):
            value = getattr(self, name)
            _check(
                isinstance(value, (int, float)) and 0 < value <= 2500.0,
                f"magnetometer.{name}",
                f"must be in (0, 2500] µT (DS Table 0-2), got {value!r}",
            )


@dataclass(frozen=True)
class MountingConfig:
    """How the device sits on the chest relative to the ``imu`` site of the model.

    Attributes:
        misalignment_sd: per-device rotation of the device frame from the site frame, rad per
            axis (small-angle rotation vector). ``bno055``: 2 deg (assumption: a strap-mounted
            module sits a few degrees off the sternum).
    """

    misalignment_sd: float = 0.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        _non_negative(self, "mounting", "misalignment_sd")


@dataclass(frozen=True)
class ClockConfig:
    """The device's sampling instants.

    Attributes:
        imu_rate_hz: accelerometer and gyroscope output rate, Hz (NDOF: 100 Hz, DS Table 3-14).
        mag_rate_hz: magnetometer output rate, Hz (NDOF: 20 Hz, DS Table 3-14); its value is
            held in the data registers between updates.
        rate_error_sd: per-device relative error of the device's clock, fraction (1e-3 = 0.1 %
            fast or slow). ``bno055``: 0.3 % (assumption: the internal RC oscillator; the
            datasheet offers an external 32 kHz crystal for better timing).
    """

    imu_rate_hz: float = 100.0
    mag_rate_hz: float = 20.0
    rate_error_sd: float = 0.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        _one_of(self, "clock", "imu_rate_hz", IMU_RATES_HZ)
        _one_of(self, "clock", "mag_rate_hz", MAG_RATES_HZ)
        _non_negative(self, "clock", "rate_error_sd")
        _check(self.rate_error_sd < 0.05, "clock.rate_error_sd", "must be below 0.05 (5 %)")


@dataclass(frozen=True)
class LinkConfig:
    """The path from the device's registers to the host, which timestamps on receipt.

    Attributes:
        mode: ``"stream"``: every device sample is sent when measured (a wired or fast link);
            ``"poll"``: the host's module reads the latest sample at a varying rate between
            ``poll_rate_min_hz`` and ``poll_rate_max_hz`` (the paper's wireless module: 10-15 Hz,
            paper section IV).
        poll_rate_min_hz: lowest polling rate, Hz (each interval is drawn uniformly in period).
        poll_rate_max_hz: highest polling rate, Hz.
        latency_s: fixed transport delay, s.
        jitter_s: mean of an exponential extra delay per packet, s (timestamp jitter).
        drop_rate: long-run fraction of packets lost, in [0, 1).
        mean_burst_length: mean number of consecutive packets lost in one outage (a two-state
            Gilbert channel; 1 = independent drops).
        min_spacing_s: shortest time between two receipts (frame transmission time), s; the
            link is FIFO so receive times are strictly increasing.
    """

    mode: Literal["stream", "poll"] = "stream"
    poll_rate_min_hz: float = 100.0
    poll_rate_max_hz: float = 100.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    drop_rate: float = 0.0
    mean_burst_length: float = 1.0
    min_spacing_s: float = 1e-4

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        _one_of(self, "link", "mode", LINK_MODES)
        _non_negative(self, "link", "latency_s", "jitter_s", "drop_rate")
        for name in ("poll_rate_min_hz", "poll_rate_max_hz", "min_spacing_s"):
            value = getattr(self, name)
            _check(
                isinstance(value, (int, float)) and math.isfinite(value) and value > 0,
                f"link.{name}",
                f"must be > 0, got {value!r}",
            )
        _check(
            self.poll_rate_min_hz <= self.poll_rate_max_hz,
            "link.poll_rate_min_hz",
            f"must be <= poll_rate_max_hz ({self.poll_rate_max_hz}), got {self.poll_rate_min_hz}",
        )
        _check(self.drop_rate < 1.0, "link.drop_rate", f"must be < 1, got {self.drop_rate}")
        _check(
            self.mean_burst_length >= 1.0,
            "link.mean_burst_length",
            f"must be >= 1 packet, got {self.mean_burst_length}",
        )
        enter_bad = self.drop_rate / (1.0 - self.drop_rate) / self.mean_burst_length
        _check(
            enter_bad <= 1.0,
            "link.mean_burst_length",
            f"too short for drop_rate {self.drop_rate}: needs >= "
            f"{self.drop_rate / (1.0 - self.drop_rate):.3g}",
        )


@dataclass(frozen=True)
class IronDipole:
    """A ferromagnetic object of the rooms, as a uniformly magnetised sphere (a dipole outside).

    Its moment is induced by the geomagnetic field plus a remanent part:
    m = (chi_volume / mu0) B_geo + m_rem.

    Attributes:
        name: the object (matches ``sim.layout.IRON_OBJECTS``).
        position_w: (3,) m, centre in the world frame (ENU).
        radius_m: radius of the equivalent sphere, m: inside it the field is the sphere's
            uniform interior field, so it stays finite and continuous near the object.
        chi_volume_m3: effective susceptibility times iron volume, m³ (induced moment per unit
            applied H).
        remanent_moment_am2: (3,) A·m², permanent moment in the world frame.
    """

    name: str
    position_w: tuple[float, float, float]
    radius_m: float
    chi_volume_m3: float
    remanent_moment_am2: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def validate(self, prefix: str) -> None:
        _check(len(self.position_w) == 3, f"{prefix}.position_w", "must have 3 components")
        _check(
            len(self.remanent_moment_am2) == 3,
            f"{prefix}.remanent_moment_am2",
            "must have 3 components",
        )
        _check(self.radius_m > 0, f"{prefix}.radius_m", f"must be > 0 m, got {self.radius_m}")
        _non_negative(self, prefix, "chi_volume_m3")


@dataclass(frozen=True)
class MagneticEnvironmentConfig:
    """The field the device sits in: a geomagnetic field plus iron objects of the rooms.

    Defaults: Sendai (38.26 N, 140.87 E, 50 m), where the paper's experiments ran, at epoch
    2026.0. WMM2025 gives F = 47 987 nT, I = 52.49 deg, D = -8.53 deg; IGRF-14 gives
    F = 47 983 nT, I = 52.49 deg, D = -8.53 deg (both evaluated offline with the pygeomag 1.1.0
    and ppigrf 2.1.0 packages; neither is a project dependency).

    Attributes:
        place: name of the place, for the metadata.
        latitude_deg: geodetic latitude, deg north.
        longitude_deg: longitude, deg east.
        intensity_ut: total field F, µT.
        inclination_deg: dip I, deg, positive downwards (northern hemisphere).
        declination_deg: D, deg, positive east of true north. World y is true north.
        iron: the iron objects (empty: geomagnetic field only).
    """

    place: str = "Sendai, Japan"
    latitude_deg: float = 38.26
    longitude_deg: float = 140.87
    intensity_ut: float = 47.987
    inclination_deg: float = 52.49
    declination_deg: float = -8.53
    iron: tuple[IronDipole, ...] = ()

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        _check(-90 <= self.latitude_deg <= 90, "magnetic.latitude_deg", "must be in [-90, 90]")
        _check(
            -180 <= self.longitude_deg <= 360, "magnetic.longitude_deg", "must be in [-180, 360]"
        )
        _check(
            20.0 <= self.intensity_ut <= 70.0,
            "magnetic.intensity_ut",
            f"must be a geomagnetic intensity in [20, 70] µT, got {self.intensity_ut}",
        )
        _check(-90 <= self.inclination_deg <= 90, "magnetic.inclination_deg", "in [-90, 90]")
        _check(-180 <= self.declination_deg <= 180, "magnetic.declination_deg", "in [-180, 180]")
        for i, dipole in enumerate(self.iron):
            dipole.validate(f"magnetic.iron[{i}]")


@dataclass(frozen=True)
class TemperatureConfig:
    """Device temperature over the recording (off by default).

    The module warms from the room towards skin temperature once strapped on:
    T(t) = end_c + (start_c - end_c) exp(-t / time_constant_s).

    Attributes:
        enabled: apply the temperature coefficients of the inertial sensors.
        start_c: temperature at t = 0, °C.
        end_c: settled temperature, °C (assumption: 32 °C, skin under clothing).
        time_constant_s: warm-up time constant, s (assumption).
        reference_c: temperature at which the turn-on bias and scale hold, °C (DS: 25 °C).
    """

    enabled: bool = False
    start_c: float = 22.0
    end_c: float = 32.0
    time_constant_s: float = 600.0
    reference_c: float = 25.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        _check(self.time_constant_s > 0, "temperature.time_constant_s", "must be > 0 s")
        for name in ("start_c", "end_c", "reference_c"):
            _check(
                -40.0 <= getattr(self, name) <= 85.0,
                f"temperature.{name}",
                "must be in the operating range [-40, 85] °C (DS Table 0-1)",
            )


@dataclass(frozen=True)
class OutputConfig:
    """The data registers: ranges, units and integer resolution.

    Attributes:
        saturate: clip each signal at its configured range.
        quantise: round to the register LSB (and clip to the int16 register).
        acc_unit: ``"m/s^2"`` (1 m/s² = 100 LSB) or ``"mg"`` (1 mg = 1 LSB); DS section 3.6.4.
        gyr_unit: ``"dps"`` (1 dps = 16 LSB) or ``"rps"`` (1 rad/s = 900 LSB); DS section 3.6.4.
            The magnetometer is always 1 µT = 16 LSB.
    """

    saturate: bool = True
    quantise: bool = True
    acc_unit: Literal["m/s^2", "mg"] = "m/s^2"
    gyr_unit: Literal["dps", "rps"] = "dps"

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        _one_of(self, "output", "acc_unit", ACC_UNITS)
        _one_of(self, "output", "gyr_unit", GYR_UNITS)


@dataclass(frozen=True)
class SensorConfig:
    """The whole simulated BNO055. Build one with :func:`sim.bno055.preset` and
    ``dataclasses.replace``; the constructor validates every field.

    Attributes:
        accelerometer, gyroscope, magnetometer: the three sensors.
        mounting: the device's placement on the chest.
        clock: device output rates and clock error.
        link: the wireless or wired path to the host.
        magnetic: the magnetic environment (place and iron).
        temperature: device temperature (off by default).
        output: registers (range clipping, LSB, units).
        population: how per-device errors are drawn from their ``*_sd`` fields:
            ``"gaussian"`` or ``"at_limit"`` (see the module docstring).
    """

    accelerometer: AccelerometerConfig = field(default_factory=AccelerometerConfig)
    gyroscope: GyroscopeConfig = field(default_factory=GyroscopeConfig)
    magnetometer: MagnetometerConfig = field(default_factory=MagnetometerConfig)
    mounting: MountingConfig = field(default_factory=MountingConfig)
    clock: ClockConfig = field(default_factory=ClockConfig)
    link: LinkConfig = field(default_factory=LinkConfig)
    magnetic: MagneticEnvironmentConfig = field(default_factory=MagneticEnvironmentConfig)
    temperature: TemperatureConfig = field(default_factory=TemperatureConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    population: Literal["gaussian", "at_limit"] = "gaussian"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if dataclasses.is_dataclass(value):
                value.validate()
        _one_of(self, "sensor", "population", POPULATIONS)


def config_to_dict(config: SensorConfig) -> dict[str, Any]:
    """A JSON-serialisable dict of ``config`` (tuples become lists), for recording metadata."""
    return dataclasses.asdict(config)


def config_from_dict(data: dict[str, Any]) -> SensorConfig:
    """Inverse of :func:`config_to_dict`. Unknown keys raise ``ValueError`` naming them."""
    return from_plain(SensorConfig, data, "sensor")
