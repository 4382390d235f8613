"""The recording checks read each column once and compute row norms without ``np.linalg.norm``,
and decide and report what they did before, bit for bit.

``psm.contract.checked_columns`` (behind ``validate_columns`` and ``psm.io.recording_arrays``)
against the frame's own columns and the checks' order of precedence; ``psm.io._row_norms``
against ``np.linalg.norm(axis=1)``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from psm.contract import checked_columns, validate_columns
from psm.errors import RecordingError
from psm.io import _row_norms, recording_arrays
from psm.synthetic_recordings import sway_recording


@pytest.mark.parametrize("scale", [1e-300, 1e-3, 1.0, 9.81, 1e3, 1e150])
def test_row_norms_are_linalg_norm_bit_for_bit(scale):
    rng = np.random.default_rng(4)
    block = rng.normal(size=(20_000, 3)) * scale
    block[:5] = [[0.0, -0.0, 0.0], [-0.0, -0.0, -0.0], [3.0, 4.0, 0.0], [1e308, 1e308, 0.0],
                 [5e-324, 0.0, 5e-324]]
    with np.errstate(over="ignore"):  # the 1e308 row overflows to inf in both
        expected = np.linalg.norm(block, axis=1)
        norms = _row_norms(block)
    np.testing.assert_array_equal(norms.view(np.int64), expected.view(np.int64))


def test_checked_columns_returns_the_columns_it_checked():
    rec = sway_recording(seconds=2.0, rate_hz=100.0, rng=np.random.default_rng(1))
    present, values = checked_columns(rec)
    assert present == validate_columns(rec) == ["mag_x", "mag_y", "mag_z"]
    assert list(values) == ["t", "acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z",
                            "mag_x", "mag_y", "mag_z"]
    for name, column in values.items():
        np.testing.assert_array_equal(column, rec[name].to_numpy(dtype=float))
    arrays = recording_arrays(rec)
    np.testing.assert_array_equal(arrays.acc, rec[["acc_x", "acc_y", "acc_z"]].to_numpy())
    np.testing.assert_array_equal(arrays.mag, rec[["mag_x", "mag_y", "mag_z"]].to_numpy())
    assert arrays.t.flags.c_contiguous and arrays.gyr.flags.c_contiguous


def test_a_non_numeric_column_is_reported_before_a_nan_in_an_earlier_one():
    rec = sway_recording(seconds=1.0, rate_hz=100.0, rng=np.random.default_rng(2))
    rec.loc[3, "acc_x"] = np.nan
    with pytest.raises(RecordingError, match=r"'acc_x' has 1 NaN/inf value\(s\), first at row 3"):
        validate_columns(rec)
    rec["gyr_z"] = rec["gyr_z"].astype(str)
    with pytest.raises(RecordingError, match=r"column 'gyr_z' is not numeric"):
        validate_columns(rec)
    rec["gyr_z"] = pd.array([True] * len(rec))
    with pytest.raises(RecordingError, match=r"column 'gyr_z' is not numeric \(dtype bool"):
        validate_columns(rec)
