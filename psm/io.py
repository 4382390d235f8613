"""Recording loaders and validation (the only file I/O of ``psm`` besides map files).

A recording is a DataFrame with ``t`` (s, strictly increasing), ``acc_x..z`` (m/s², specific
force, sensor frame), ``gyr_x..z`` (rad/s) and optionally ``mag_x..z`` (µT): DESIGN.md section 3.
Loaders convert units at the edge and validate:

* missing columns, empty files, NaN or infinite values (named by column and first row),
* non-increasing timestamps (first offending row),
* a gyroscope declared rad/s that looks like deg/s (any |value| > 35 rad/s, beyond the 2000 °/s
  range of common MEMS gyroscopes, or a median rate norm above 6 rad/s, which no trunk sustains),
* an accelerometer declared m/s² that looks like g (median norm < 3).

``on_invalid="drop"`` removes rows with NaN/inf instead of failing; the dropped stretch then shows
up as a gap (:func:`find_gaps`), which the PSM reports and recovers from.

SisFall (``load_sisfall``): nine integer columns per line ending in ``;`` (ADXL345 ±16 g 13 bit,
ITG3200 ±2000 °/s 16 bit, MMA8451Q ±8 g 14 bit), 200 Hz, no timestamps, no magnetometer. The
device sits at the **waist** with −y up; by default axes are remapped to a body frame with z up
(x_b = x_s, y_b = z_s, z_b = −y_s, a proper rotation) so that standing reads +g on z.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

ACC = ("acc_x", "acc_y", "acc_z")
GYR = ("gyr_x", "gyr_y", "gyr_z")
MAG = ("mag_x", "mag_y", "mag_z")
REQUIRED = ("t", *ACC, *GYR)
G0 = 9.80665
ACC_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "g": G0}
GYRO_UNITS = {"rad/s": 1.0, "deg/s": np.pi / 180.0}
MAG_UNITS = {"uT": 1.0, "mT": 1000.0, "G": 100.0}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
GYRO_RAD_MAX = 35.0     # rad/s (2000 °/s)
GYRO_MEDIAN_MAX = 6.0   # rad/s
ACC_MEDIAN_MIN = 3.0    # m/s²
SISFALL_RATE_HZ = 200.0
FORMATS = ("csv", "sisfall")


class RecordingError(ValueError):
    """A recording is malformed; the message names the column and the fix."""


@dataclass(frozen=True)
class RecordingArrays:
    """Validated contiguous arrays of a recording: t (N,) s, acc/gyr (N, 3), mag (N, 3) or None."""

    t: np.ndarray
    acc: np.ndarray
    gyr: np.ndarray
    mag: np.ndarray | None


@dataclass(frozen=True)
class Gap:
    """A sample interval longer than the allowed maximum: before row ``index``."""

    index: int
    t_start: float
    duration_s: float


def _check_finite(frame: pd.DataFrame, columns: tuple[str, ...]) -> None:
    for col in columns:
        values = frame[col].to_numpy(dtype=float)
        bad = ~np.isfinite(values)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise RecordingError(f"column {col!r} has {int(bad.sum())} NaN/inf value(s), first at "
                                 f"row {row}; clean the file or load with on_invalid='drop'")


def validate_recording(frame: pd.DataFrame, *, gyro_unit: str = "rad/s",
                       acc_unit: str = "m/s^2") -> None:
    """Raise :class:`RecordingError` if ``frame`` breaks the recording contract.

    ``gyro_unit`` / ``acc_unit`` are the units the values are *declared* to be in (after any
    conversion, "rad/s" and "m/s^2"); the plausibility checks are only made for those.
    """
    if len(frame) == 0:
        raise RecordingError("recording is empty (no samples)")
    missing = [c for c in REQUIRED if c not in frame.columns]
    if missing:
        raise RecordingError(f"recording lacks column(s) {missing}; required: {list(REQUIRED)}"
                             f" (+ optional {list(MAG)})")
    present_mag = [c for c in MAG if c in frame.columns]
    if present_mag and len(present_mag) != 3:
        raise RecordingError(f"recording has {present_mag} but needs all of {list(MAG)} or none")
    for col in (*REQUIRED, *present_mag):
        if not pd.api.types.is_numeric_dtype(frame[col]):
            raise RecordingError(f"column {col!r} is not numeric (dtype {frame[col].dtype})")
    _check_finite(frame, (*REQUIRED, *present_mag))
    t = frame["t"].to_numpy(dtype=float)
    dt = np.diff(t)
    if np.any(dt <= 0):
        row = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise RecordingError(f"column 't' is not strictly increasing at row {row} "
                             f"(t={t[row - 1]!r} then {t[row]!r} s)")
    gyr = frame[list(GYR)].to_numpy(dtype=float)
    if gyro_unit == "rad/s":
        peak = np.abs(gyr).max(axis=0)
        if peak.max() > GYRO_RAD_MAX:
            col = GYR[int(peak.argmax())]
            raise RecordingError(f"column {col!r} reaches {peak.max():.1f}, beyond any gyroscope "
                                 f"in rad/s: the values look like deg/s; declare gyro unit deg/s")
        if np.median(np.linalg.norm(gyr, axis=1)) > GYRO_MEDIAN_MAX:
            raise RecordingError("columns gyr_x..z have a median norm above "
                                 f"{GYRO_MEDIAN_MAX} rad/s: they look like deg/s; declare deg/s")
    if acc_unit == "m/s^2":
        acc = frame[list(ACC)].to_numpy(dtype=float)
        if np.median(np.linalg.norm(acc, axis=1)) < ACC_MEDIAN_MIN:
            raise RecordingError("columns acc_x..z have a median norm below "
                                 f"{ACC_MEDIAN_MIN} m/s²: they look like g; declare acc unit g")


def recording_arrays(frame: pd.DataFrame) -> RecordingArrays:
    """Validate and extract contiguous float64 arrays."""
    validate_recording(frame)
    mag = None
    if all(c in frame.columns for c in MAG):
        mag = np.ascontiguousarray(frame[list(MAG)].to_numpy(dtype=float))
    return RecordingArrays(t=np.ascontiguousarray(frame["t"].to_numpy(dtype=float)),
                           acc=np.ascontiguousarray(frame[list(ACC)].to_numpy(dtype=float)),
                           gyr=np.ascontiguousarray(frame[list(GYR)].to_numpy(dtype=float)),
                           mag=mag)


def find_gaps(t: np.ndarray, *, max_interval_s: float) -> list[Gap]:
    """Intervals longer than ``max_interval_s`` (s): each as a :class:`Gap`."""
    dt = np.diff(np.asarray(t, dtype=float))
    return [Gap(index=int(i) + 1, t_start=float(t[i]), duration_s=float(dt[i]))
            for i in np.flatnonzero(dt > max_interval_s)]


def nominal_rate_hz(t: np.ndarray) -> float:
    """Nominal sample rate (Hz): 1 / median interval."""
    if len(t) < 2:
        raise RecordingError("recording needs at least two samples to know its rate")
    return float(1.0 / np.median(np.diff(t)))


def _drop_invalid(frame: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in (*REQUIRED, *MAG) if c in frame.columns]
    values = frame[cols].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=float)
    keep = np.isfinite(values).all(axis=1)
    return frame.loc[keep].reset_index(drop=True)


def _unit(table: dict, value: str, option: str) -> float:
    if value not in table:
        raise RecordingError(f"{option}={value!r}: allowed values are {sorted(table)}")
    return table[value]


def load_csv(path: str | os.PathLike, *, acc_unit: str = "m/s^2", gyro_unit: str = "rad/s",
             mag_unit: str = "uT", time_unit: str = "s",
             on_invalid: str = "error") -> pd.DataFrame:
    """Load a CSV recording with the declared units; returns SI columns, validated."""
    if on_invalid not in ("error", "drop"):
        raise RecordingError(f"on_invalid={on_invalid!r}: allowed values are ['drop', 'error']")
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"recording file {str(path)!r} does not exist")
    if path.stat().st_size == 0:
        raise RecordingError(f"recording file {str(path)!r} is empty")
    try:
        frame = pd.read_csv(path)
    except pd.errors.EmptyDataError as exc:
        raise RecordingError(f"recording file {str(path)!r} is empty") from exc
    if len(frame) == 0:
        raise RecordingError(f"recording file {str(path)!r} has a header but no samples")
    missing = [c for c in REQUIRED if c not in frame.columns]
    if missing:
        raise RecordingError(f"{path.name}: missing column(s) {missing}; required: "
                             f"{list(REQUIRED)} (+ optional {list(MAG)})")
    if on_invalid == "drop":
        frame = _drop_invalid(frame)
    scales = {"t": _unit(TIME_UNITS, time_unit, "time_unit")}
    scales.update(dict.fromkeys(ACC, _unit(ACC_UNITS, acc_unit, "acc_unit")))
    scales.update(dict.fromkeys(GYR, _unit(GYRO_UNITS, gyro_unit, "gyro_unit")))
    scales.update(dict.fromkeys(MAG, _unit(MAG_UNITS, mag_unit, "mag_unit")))
    # plausibility is checked on the values as declared, before conversion
    validate_recording(frame, gyro_unit=gyro_unit, acc_unit=acc_unit)
    out = frame.copy()
    for col, scale in scales.items():
        if col in out.columns and scale != 1.0:
            out[col] = out[col].astype(float) * scale
    return out


_SISFALL_LINE = re.compile(r"^\s*(-?\d+\s*,\s*){8}-?\d+\s*;?\s*$")


def load_sisfall(path: str | os.PathLike, *, remap_axes: bool = True) -> pd.DataFrame:
    """Load a SisFall ``.txt`` file (ADXL345 accelerometer, ITG3200 gyroscope) in SI units.

    The MMA8451Q columns are ignored. t = 5 ms × row. Returns the recording DataFrame.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"SisFall file {str(path)!r} does not exist")
    rows = []
    with path.open() as fh:
        for lineno, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            if not _SISFALL_LINE.match(line):
                raise RecordingError(f"{path.name} line {lineno}: expected nine integers ending "
                                     f"in ';' (SisFall format), got {line.strip()[:60]!r}")
            rows.append([int(v) for v in line.strip().rstrip(";").split(",")])
    if not rows:
        raise RecordingError(f"SisFall file {str(path)!r} is empty")
    raw = np.asarray(rows, dtype=float)
    acc = raw[:, 0:3] * (2.0 * 16.0 / 2**13) * G0
    gyr = raw[:, 3:6] * (2.0 * 2000.0 / 2**16) * (np.pi / 180.0)
    if remap_axes:
        acc = np.column_stack([acc[:, 0], acc[:, 2], -acc[:, 1]])
        gyr = np.column_stack([gyr[:, 0], gyr[:, 2], -gyr[:, 1]])
    frame = pd.DataFrame({"t": np.arange(len(raw)) / SISFALL_RATE_HZ})
    for i, col in enumerate(ACC):
        frame[col] = acc[:, i]
    for i, col in enumerate(GYR):
        frame[col] = gyr[:, i]
    validate_recording(frame)
    return frame


def detect_format(path: str | os.PathLike) -> str:
    """"sisfall" if the first non-empty line is nine integers ending in ';', else "csv"."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"recording file {str(path)!r} does not exist")
    with path.open(errors="replace") as fh:
        for line in fh:
            if line.strip():
                return "sisfall" if _SISFALL_LINE.match(line) else "csv"
    return "csv"  # empty: load_csv reports it


def load_recording(path: str | os.PathLike, *, fmt: str = "auto", acc_unit: str = "m/s^2",
                   gyro_unit: str = "rad/s", on_invalid: str = "error") -> pd.DataFrame:
    """Dispatch on ``fmt`` ("auto" (default: :func:`detect_format`), "csv" or "sisfall")."""
    if fmt == "auto":
        fmt = detect_format(path)
    if fmt == "sisfall":
        return load_sisfall(path)
    if fmt == "csv":
        return load_csv(path, acc_unit=acc_unit, gyro_unit=gyro_unit, on_invalid=on_invalid)
    raise RecordingError(f"format={fmt!r}: allowed values are {['auto', *FORMATS]}")
