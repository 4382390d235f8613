"""One PSM set-up (psm.factory.build_psm, scenarios.pipeline.psm_for_recording): the wearer's body,
the recording's own rate, the map; and every sensor preset run through ``scenarios.run`` (a fast
trial), its measured orientation checked against the truth."""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from psm.config import PSMParams
from psm.factory import body_params, build_psm
from scenarios.pipeline import psm_for_recording, recording_rate_hz
from sim.bno055 import PRESET_NAMES
from sim.participants import get_participant
from sim.recording import Recording, record
from sim.trial import TrialKey, simulate_trial

KEY = TrialKey("p1", "fast", 0, 0, False)  # scenarios.run --speed fast (its defaults otherwise)
DEFAULT_PRESET = "bno055"


def tilt_error_deg(psm_frame: pd.DataFrame, frame: pd.DataFrame) -> np.ndarray:
    """Per sample, the angle (deg) between gravity in the sensor frame by the PSM's measured
    quaternion and by the true one (heading plays no part)."""
    up = np.array([0.0, 0.0, 1.0])
    measured = Rotation.from_quat(psm_frame[["q_m_w", "q_m_x", "q_m_y", "q_m_z"]].to_numpy(),
                                  scalar_first=True).inv().apply(up)
    true = Rotation.from_quat(frame[["true_qw", "true_qx", "true_qy", "true_qz"]].to_numpy(),
                              scalar_first=True).inv().apply(up)
    return np.degrees(np.arccos(np.clip(np.sum(measured * true, axis=1), -1.0, 1.0)))


def test_body_params_take_the_wearers_body_and_name_a_missing_field():
    body = get_participant("p3")
    params = body_params(body.to_dict())
    assert (params.m_b, params.l_b, params.r_b) == (body.m_b, body.l_b, body.r_b)
    assert body_params(body) == params
    assert body_params(None) == PSMParams()
    assert body_params(body, PSMParams(horizon=4)).horizon == 4
    with pytest.raises(ValueError, match="r_b"):
        body_params({"m_b": 30.0, "l_b": 0.3})


def test_build_psm_uses_the_rate_and_body_it_is_given():
    psm = build_psm(rate_hz=12.0, body={"m_b": 31.0, "l_b": 0.27, "r_b": 0.16})
    assert psm.rate_hz == 12.0
    assert (psm.params.m_b, psm.params.l_b, psm.params.r_b) == (31.0, 0.27, 0.16)
    assert psm.pendulum.m_b == 31.0
    with pytest.raises(ValueError, match="rate_hz"):
        build_psm(rate_hz=math.nan)


@pytest.fixture(scope="module")
def trial():
    return simulate_trial(KEY)


@pytest.fixture(scope="module")
def recordings(trial):
    return {name: record(trial, name) for name in PRESET_NAMES}


def test_the_recordings_own_rate_is_used(recordings):
    assert recording_rate_hz(recordings["bno055"]) == pytest.approx(100.0)
    assert recording_rate_hz(recordings["paper-link"]) == pytest.approx(12.0)
    rec = recordings["paper-link"]
    assert psm_for_recording(rec).rate_hz == pytest.approx(12.0)
    # without a sensor configuration in the metadata: 1 / median interval of the timestamps
    bare = Recording(frame=rec.frame, metadata={"participant": rec.metadata["participant"]})
    rate = recording_rate_hz(bare)
    assert rate == pytest.approx(1.0 / np.median(np.diff(rec.frame["t"])))
    assert 10.0 <= rate <= 15.0


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """``python -m scenarios.run --speed fast --sensor NAME`` per preset: its output folder."""
    from scenarios import run as run_cmd

    out = {}
    for name in PRESET_NAMES:
        folder = tmp_path_factory.mktemp(name) / "run"
        with contextlib.redirect_stdout(io.StringIO()):
            assert run_cmd.main(["--speed", "fast", "--sensor", name, "--out", str(folder)]) == 0
        out[name] = folder
    return out


@pytest.fixture(scope="module")
def tilt_errors(runs):
    return {name: tilt_error_deg(pd.read_parquet(folder / "psm.parquet"),
                                 pd.read_parquet(folder / "recording.parquet"))
            for name, folder in runs.items()}


def test_scenarios_run_tells_the_psm_the_links_rate(runs, recordings):
    for name, folder in runs.items():
        config = json.loads((folder / "config.json").read_text())  # the resolved spec
        assert config["psm"]["rate"] == "link"
        assert config["resolved"]["rate_hz"] == pytest.approx(
            recording_rate_hz(recordings[name]))
    assert json.loads((runs["paper-link"] / "config.json").read_text())["resolved"]["rate_hz"] \
        == pytest.approx(12.0)


def test_scenarios_run_psm_output_is_the_one_set_up_psm(runs, recordings):
    rec = recordings["paper-link"]
    psm_frame = pd.read_parquet(runs["paper-link"] / "psm.parquet")
    direct = psm_for_recording(rec).run(rec.frame)
    np.testing.assert_array_equal(psm_frame["q_m_w"].to_numpy(), direct["q_m_w"].to_numpy())
    np.testing.assert_array_equal(psm_frame["E_theta"].to_numpy(), direct["E_theta"].to_numpy())


def test_every_presets_measured_orientation_tracks_the_truth(tilt_errors):
    """Median tilt error of the PSM's measured orientation per preset: the ideal sensor within
    1°, the default and the paper's link within 10°, the worst-case BNO055 within 25° (its
    mounting and calibration errors are large by design)."""
    bounds = {"ideal": 1.0, "bno055": 10.0, "paper-link": 10.0, "bno055-worst": 25.0}
    assert set(bounds) == set(PRESET_NAMES)
    for name, err in tilt_errors.items():
        assert np.isfinite(err).all(), name
        assert np.median(err) < bounds[name], (name, float(np.median(err)))


def test_paper_link_tilt_error_is_within_2_deg_of_the_default_presets(tilt_errors):
    """Told the real 12 Hz (not 100 Hz), VQF integrates the 10-15 Hz link with the right step."""
    assert abs(np.median(tilt_errors["paper-link"])
               - np.median(tilt_errors[DEFAULT_PRESET])) < 2.0
