"""The command line: assess writes its outputs; bad input exits with a clear error."""

import json

import numpy as np

from psm.__main__ import main
from psm.synthetic import violent_swing_recording


def test_assess_prints_shares_and_writes_outputs(tmp_path, capsys):
    rec = violent_swing_recording(rate_hz=50.0, rng=np.random.default_rng(0), quiet_s=2.0,
                                  swing_s=2.0)
    path = tmp_path / "swing.csv"
    rec.to_csv(path, index=False)
    assert main(["assess", str(path), "--out", str(tmp_path / "out")]) == 0
    text = capsys.readouterr().out
    assert "orientation" in text and "worst episodes" in text
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["shares"]["flagged"]["any"] > 0.1
    assert (tmp_path / "out" / "psm_assess.png").stat().st_size > 1000
    assert (tmp_path / "out" / "psm_output.csv").is_file()


def test_assess_reports_bad_files(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("t,acc_x\n0,1\n")
    assert main(["assess", str(path)]) == 2
    assert "missing column" in capsys.readouterr().err
    good = tmp_path / "good.csv"
    violent_swing_recording(rate_hz=50.0, quiet_s=1.0, swing_s=1.0).to_csv(good, index=False)
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"nope")
    assert main(["assess", str(good), "--map", str(broken), "--out", str(tmp_path / "o")]) == 2
    assert "corrupt" in capsys.readouterr().err
