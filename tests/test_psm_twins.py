"""PSM.run_twins (a trial and its twin: the rows they begin with run once) gives run() of each,
bit for bit, and leaves the state of run(twin); where nothing is shared, or the set-up cannot
resume (zero-phase filter), it runs both whole."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from psm import PSM, PSMParams
from psm.synthetic_recordings import sway_recording, violent_swing_recording

RATE_HZ = 100.0


def _twin(recording: pd.DataFrame, from_row: int, rng: np.random.Generator) -> pd.DataFrame:
    """``recording`` with its rows from ``from_row`` on disturbed (a stumble in the twin)."""
    twin = recording.copy()
    rows = slice(from_row, None)
    for c in ("acc_x", "acc_y", "gyr_z"):
        twin.loc[twin.index[rows], c] += rng.normal(0.0, 0.5, len(twin) - from_row)
    return twin


def _assert_same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    floats = [c for c in a.columns if a[c].dtype == np.float64]
    assert a[floats].to_numpy().tobytes() == b[floats].to_numpy().tobytes()


@pytest.mark.parametrize("from_row", [0, 1, 700, 1499, None])
def test_run_twins_is_run_of_each_bit_for_bit(from_row):
    rng = np.random.default_rng(2)
    recording = sway_recording(seconds=15.0, rate_hz=RATE_HZ, rng=rng)
    twin = recording.copy() if from_row is None else _twin(recording, from_row, rng)
    psm = PSM(rate_hz=RATE_HZ)
    first, second = psm.run_twins(recording, twin)
    state = psm.state.vector.copy()
    _assert_same(first, psm.run(recording))
    _assert_same(second, psm.run(twin))
    np.testing.assert_array_equal(state, psm.state.vector)
    # the state afterwards is run(twin)'s: streaming on gives the same samples
    more = sway_recording(seconds=2.0, rate_hz=RATE_HZ, rng=rng)
    more["t"] += twin["t"].iloc[-1] + 1.0 / RATE_HZ
    psm.run_twins(recording, twin)
    after_twins = psm.run(more, resume=True)
    psm.run(twin)
    _assert_same(after_twins, psm.run(more, resume=True))


def test_run_twins_of_different_lengths_and_without_the_magnetometer():
    rng = np.random.default_rng(3)
    recording = violent_swing_recording(rate_hz=RATE_HZ, rng=rng)
    longer = pd.concat([recording, recording.iloc[-200:].assign(
        t=recording["t"].iloc[-200:] + recording["t"].iloc[-1] + 0.01)], ignore_index=True)
    no_mag = recording.drop(columns=["mag_x", "mag_y", "mag_z"], errors="ignore")
    psm = PSM(rate_hz=RATE_HZ)
    for a, b in ((recording, longer), (longer, recording), (recording, no_mag)):
        first, second = psm.run_twins(a, b)
        _assert_same(first, psm.run(a))
        _assert_same(second, psm.run(b))


@pytest.mark.parametrize("setup", ["zero_phase", "imufusion"])
def test_run_twins_runs_both_whole_where_the_set_up_cannot_resume(setup):
    """The zero-phase filter is not causal, and imufusion's filter has no state to copy: both
    recordings run whole, with the same numbers."""
    from psm.orientation import OrientationConfig

    rng = np.random.default_rng(4)
    recording = sway_recording(seconds=6.0, rate_hz=RATE_HZ, rng=rng)
    twin = _twin(recording, 300, rng)
    psm = (PSM(rate_hz=RATE_HZ, params=PSMParams(filter_mode="zero_phase")) if setup == "zero_phase"
           else PSM(rate_hz=RATE_HZ, orientation=OrientationConfig(filter="imufusion")))
    first, second = psm.run_twins(recording, twin)
    _assert_same(first, psm.run(recording))
    _assert_same(second, psm.run(twin))
