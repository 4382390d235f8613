"""The command line: assess writes its outputs; bad input exits with a clear error."""

import json

import numpy as np

from psm.__main__ import main
from psm.synthetic_recordings import violent_swing_recording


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


def test_assess_detects_the_format_so_it_needs_no_options(tmp_path, capsys, monkeypatch):
    """``python -m psm assess FILE`` alone: a SisFall .txt is recognised by its lines, a CSV
    with extra (non-numeric) columns is read as CSV and the extra columns are ignored."""
    from psm.io import detect_format
    from tests.shared_data import shared_dir

    lines = "   7,-255, -13,  -1,  -3,  18,  14,-996,  70;\r\n" * 3
    (tmp_path / "D01_X_R01.txt").write_text(lines)
    assert detect_format(tmp_path / "D01_X_R01.txt") == "sisfall"
    rec = violent_swing_recording(rate_hz=50.0, quiet_s=1.0, swing_s=1.0)
    rec["label"] = "swing"
    rec["note_id"] = 7
    rec.to_csv(tmp_path / "extra.csv", index=False)
    assert detect_format(tmp_path / "extra.csv") == "csv"
    monkeypatch.chdir(tmp_path)
    assert main(["assess", "extra.csv"]) == 0
    assert (tmp_path / "extra_psm" / "summary.json").is_file()
    shared = shared_dir()
    if shared is not None:
        path = shared / "data" / "sisfall" / "SA01" / "D07_SA01_R01.txt"
        assert main(["assess", str(path)]) == 0
        assert "2400 samples" in capsys.readouterr().out


def test_falls_vs_activities_auc_per_file():
    """Falls with larger peaks than every activity in every feature give AUC 1; the ADL peaks
    are read on the scored frames only (a spike in the warm-up does not count)."""
    import numpy as np
    import pandas as pd

    from psm.__main__ import falls_vs_activities_auc

    t = np.arange(0, 5, 0.005)

    def files(amplitude, warmup_spike=0.0):
        acc = np.tile([0.0, 0.0, 9.81], (t.size, 1))
        gyr = np.zeros((t.size, 3))
        burst = (t > 3) & (t < 3.3)
        gyr[burst, 0] = amplitude
        acc[burst] = 9.81 * np.array([0.0, np.sin(amplitude / 4), np.cos(amplitude / 4)])
        acc[burst, 2] += amplitude
        rec = pd.DataFrame({"t": t, **{f"acc_{a}": acc[:, i] for i, a in enumerate("xyz")},
                            **{f"gyr_{a}": gyr[:, i] for i, a in enumerate("xyz")}})
        e = np.where(burst, amplitude / 100, 0.0)
        e[:10] = warmup_spike
        psm = pd.DataFrame({"E_theta": e, "E_omega": e, "warmup": t < 0.2})
        return rec, psm

    recs, frames = {}, {}
    for i, amp in enumerate([0.5, 1.0, 1.5]):
        recs[f"D{i}"], frames[f"D{i}"] = files(amp, warmup_spike=99.0)
    for i, amp in enumerate([2.0, 3.0]):
        recs[f"F{i}"], frames[f"F{i}"] = files(amp)
    text = falls_vs_activities_auc(recs, frames, ["D0", "D1", "D2"], ["F0", "F1"])
    lines = [ln for ln in text.splitlines() if "AUC" in ln and ln.startswith("  ")]
    assert len(lines) == 5 and all(ln.endswith("AUC 1.000") for ln in lines), text
