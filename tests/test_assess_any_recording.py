"""``psm assess`` on the testbed's own ``recording.parquet`` reproduces the PSM output of the run
that made it: same body (from the file's metadata), same rate, same numbers
bit for bit; levels equal wherever the assess output does not mark them ``unknown``."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from psm.__main__ import main
from psm.quality import UNKNOWN


@pytest.fixture(scope="module")
def testbed_recording(tmp_path_factory):
    from scenarios.pipeline import psm_for_recording, simulate_and_record
    from sim.recording import write_recording
    from sim.trial import TrialKey

    rec = simulate_and_record(TrialKey("p2", "fast", 0, 0, True))
    path = tmp_path_factory.mktemp("rec") / "recording.parquet"
    write_recording(path, rec)
    return path, rec, psm_for_recording(rec).run(rec.frame)


@pytest.mark.parametrize("chunk_rows", [360_000, 700])
def test_assess_on_a_testbed_recording_reproduces_the_runs_psm_output(testbed_recording,
                                                                      tmp_path, chunk_rows):
    path, rec, expected = testbed_recording
    out = tmp_path / "o"
    assert main(["assess", str(path), "--out", str(out), "--chunk-rows", str(chunk_rows)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["format"] == "parquet" and summary["rate_hz"] == 100.0
    body = rec.metadata["participant"]
    assert [summary["params"][k] for k in ("m_b", "l_b", "r_b")] == \
        [body["m_b"], body["l_b"], body["r_b"]]
    assert summary["body_source"] == "the recording's metadata"
    got = pd.read_parquet(out / "psm_output.parquet")
    assert len(got) == len(expected)
    for col in expected.columns:
        if not col.startswith("level_"):
            assert np.array_equal(got[col].to_numpy(), expected[col].to_numpy()), col
    for col in ("level_theta", "level_omega"):
        known = got[col].astype(str) != UNKNOWN
        assert known.mean() > 0.9
        assert (got.loc[known, col].astype(str).to_numpy()
                == expected.loc[known, col].astype(str).to_numpy()).all()
        assert (~known == got["warmup"] | (got["quality"].astype(str) != "ok")).all()


def test_options_override_the_files_body(testbed_recording, tmp_path):
    path, _, _ = testbed_recording
    assert main(["assess", str(path), "--out", str(tmp_path / "o"), "--mass-kg", "40"]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["params"]["m_b"] == 40.0
    assert "m_b=40 from options" in summary["body_source"]


def test_a_corrupt_parquet_file_is_a_clear_error(testbed_recording, tmp_path, capsys):
    path, _, _ = testbed_recording
    bad = tmp_path / "recording.parquet"
    data = path.read_bytes()
    bad.write_bytes(data[:4] + bytes(200) + data[204:])
    assert main(["assess", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Parquet" in err
