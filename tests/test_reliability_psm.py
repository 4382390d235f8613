"""Reliability of ``psm``: bad input at every edge of ``python -m psm`` and the Python
API, the sample-quality rule, units against physics, outputs as one set. Each test is a row of
the table in docs/reliability.md."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from psm import PSM
from psm.__main__ import main
from psm.contract import STANDARD_GRAVITY as G0
from psm.errors import MapFileError, OptionError, PsmTestbedError, RecordingError
from psm.io import load_csv
from psm.model import Sample
from psm.output_folder import OUTPUT_MARKER, output_folder
from psm.probability_map import load_map
from psm.quality import (
    UNKNOWN,
    QualityConfig,
    frozen_samples,
    saturated_samples,
    spread_over_window,
    unknown_mask,
)
from psm.synthetic_recordings import sway_recording, violent_swing_recording

OUTPUTS = {"psm_output.csv", "psm_output.parquet", "psm_assess.png", "summary.json",
           OUTPUT_MARKER}


def _sway(seconds=10.0, rate_hz=100.0):
    return sway_recording(seconds=seconds, rate_hz=rate_hz, rng=np.random.default_rng(1))


def _csv(tmp_path, frame, name="rec.csv"):
    path = tmp_path / name
    frame.to_csv(path, index=False)
    return path


def _assess(capsys, *argv):
    code = main(["assess", *map(str, argv)])
    cap = capsys.readouterr()
    return code, cap.out, cap.err.strip()


def _one_line_error(capsys, *argv, words=()):
    code, _, err = _assess(capsys, *argv)
    assert code == 2, err
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)
    return err


# ----- refuse to judge what was not measured -----

def test_two_rows_are_refused_as_too_short(tmp_path, capsys):
    path = _csv(tmp_path, _sway().iloc[:2])
    _one_line_error(capsys, path, "--out", tmp_path / "o", words=("too short", "N_w = 32"))
    assert not (tmp_path / "o").exists()


def test_forty_rows_state_how_few_samples_were_assessed(tmp_path, capsys):
    path = _csv(tmp_path, _sway().iloc[:40])
    code, out, _ = _assess(capsys, path, "--out", tmp_path / "o")
    assert code == 0
    assert "assessed 9 of 40 samples" in out and "31 warm-up" in out
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["assessed_samples"] == 9 and summary["unknown_by_reason"]["warmup"] == 31


def test_a_one_hz_file_is_refused_as_too_sparse(tmp_path, capsys):
    path = _csv(tmp_path, _sway(seconds=60).iloc[::100])
    _one_line_error(capsys, path, "--out", tmp_path / "o",
                    words=("median interval 1 s", "max_interval_s=0.5", "gap"))


def test_a_declared_rate_contradicting_the_timestamps_is_refused(tmp_path, capsys):
    path = _csv(tmp_path, _sway())
    _one_line_error(capsys, path, "--rate-hz", "3", "--out", tmp_path / "o",
                    words=("--rate-hz=3", "contradicts", "100 Hz"))


@pytest.mark.parametrize("value", ["0", "-5", "nan", "inf"])
def test_rate_zero_negative_or_not_finite_is_refused(tmp_path, capsys, value):
    path = _csv(tmp_path, _sway())
    _one_line_error(capsys, path, "--rate-hz", value, "--out", tmp_path / "o",
                    words=("--rate-hz",))


def test_shares_exclude_warm_up_and_gaps(tmp_path, capsys):
    rec = _sway(seconds=20)
    rec.loc[1000:, "t"] += 5.0  # a 5 s dropout
    path = _csv(tmp_path, rec)
    code, out, _ = _assess(capsys, path, "--out", tmp_path / "o")
    assert code == 0 and "gap: 5.010 s before row 1000" in out
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["unknown_by_reason"]["warmup"] == 62  # 31 after the start, 31 after the gap
    assert s["shares"]["assessed_time_s"] == pytest.approx((2000 - 62) / 100.0, abs=0.02)
    frame = pd.read_parquet(tmp_path / "o" / "psm_output.parquet")
    assert (frame.loc[frame["warmup"], "level_theta"] == UNKNOWN).all()
    for q in ("theta", "omega"):
        assert sum(s["shares"][q].values()) == pytest.approx(1.0)


def test_frozen_channel_is_unknown_and_the_psm_recovers(tmp_path):
    rec = _sway(seconds=20)
    frozen = slice(800, 999)  # (.loc: inclusive) the gyroscope repeats one packet for 2 s
    for c in ("gyr_x", "gyr_y", "gyr_z"):
        rec.loc[frozen, c] = rec.loc[800, c]
    path = _csv(tmp_path, rec)
    assert main(["assess", str(path), "--out", str(tmp_path / "o")]) == 0
    out = pd.read_parquet(tmp_path / "o" / "psm_output.parquet")
    levels = out["level_theta"].astype(str).to_numpy()
    assert (levels[800:1000] == UNKNOWN).all()
    assert (levels[1000:1000 + 31] == UNKNOWN).all()  # the window still holds frozen samples
    assert (levels[1031:] != UNKNOWN).all()  # known again: recovered
    assert (out["quality"].astype(str).to_numpy()[800:1000] == "frozen").all()


def test_saturated_accelerometer_is_unknown_by_declared_range_and_by_plateau():
    cfg = QualityConfig()
    acc = np.tile([0.0, 0.0, G0], (100, 1))
    assert not saturated_samples(acc, None, cfg).any()  # constant, not clipped
    acc[40:43, 0] = 4 * G0  # a clipping plateau at the extreme
    assert saturated_samples(acc, None, cfg)[40:43].all()
    assert saturated_samples(acc, None, cfg).sum() == 3
    assert saturated_samples(acc, 4 * G0, cfg)[40:43].all()
    acc[60, 1] = 3.99 * G0  # one sample at the declared range, no plateau
    assert saturated_samples(acc, 4 * G0, cfg)[60] and not saturated_samples(acc, None, cfg)[60]


def test_frozen_needs_long_exact_repeats_and_a_held_magnetometer_is_not_frozen():
    cfg = QualityConfig()
    t = np.arange(200) / 100.0
    mag = np.repeat(np.random.default_rng(0).normal(size=(40, 3)), 5, axis=0)  # 20 Hz held
    assert not frozen_samples(t, mag, cfg).any()
    stuck = mag.copy()
    stuck[100:160] = stuck[100]
    assert frozen_samples(t, stuck, cfg)[100:160].all()


def test_unknown_spreads_over_the_error_window_only():
    bad = np.zeros(100, dtype=bool)
    bad[10] = True
    spread = spread_over_window(bad, 32)
    assert spread[10:42].all() and not spread[:10].any() and not spread[42:].any()
    assert unknown_mask(np.arange(100) < 5, bad, 32)[:5].all()


def test_sisfall_excerpt_has_no_frozen_or_saturated_samples(capsys, tmp_path):
    from tests.shared_data import shared_dir

    shared = shared_dir()
    if shared is None:
        pytest.skip("shared SisFall excerpt not found")
    path = shared / "data" / "sisfall" / "SA01" / "D07_SA01_R01.txt"
    assert main(["assess", str(path), "--out", str(tmp_path / "o")]) == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["unknown_by_reason"] == {"warmup": 31, "frozen": 0, "saturated": 0}


# ----- units that cannot be mistaken -----

@pytest.mark.parametrize(("scale", "declared", "likely"), [
    (1000.0 / G0, "m/s^2", "mg"), (1000.0, "m/s^2", "mm/s^2"), (1.0 / G0, "m/s^2", "look like g"),
    (1.0, "g", "look like m/s^2"),
])
def test_accelerometer_unit_is_checked_against_gravity(tmp_path, capsys, scale, declared,
                                                       likely):
    rec = _sway()
    for c in ("acc_x", "acc_y", "acc_z"):
        rec[c] *= scale
    _one_line_error(capsys, _csv(tmp_path, rec), "--acc-unit", declared, "--out",
                    tmp_path / "o", words=("acc_x..z", likely))


def test_raw_lsb_counts_are_refused_naming_no_unit(tmp_path, capsys):
    rec = _sway()
    for c in ("acc_x", "acc_y", "acc_z"):
        rec[c] = np.round(rec[c] / G0 * 16384.0 * 37)  # far from any unit
    _one_line_error(capsys, _csv(tmp_path, rec), "--out", tmp_path / "o",
                    words=("raw LSB",))


def test_mg_and_ms_are_declared_units(tmp_path):
    rec = _sway()
    raw = rec.copy()
    raw["t"] *= 1000.0
    for c in ("acc_x", "acc_y", "acc_z"):
        raw[c] = raw[c] / G0 * 1000.0
    back = load_csv(_csv(tmp_path, raw), acc_unit="mg", time_unit="ms")
    assert np.allclose(back["acc_z"], rec["acc_z"]) and np.allclose(back["t"], rec["t"])


def test_deg_per_s_declared_on_rad_per_s_data_is_a_warning(tmp_path, caplog):
    rec = _sway()
    rec[["gyr_x", "gyr_y", "gyr_z"]] *= 0.05  # a nearly still trunk in rad/s
    with caplog.at_level("WARNING", logger="psm.io"):
        load_csv(_csv(tmp_path, rec), gyro_unit="deg/s")
    assert "declare gyro unit rad/s" in caplog.text


def test_gyro_in_deg_per_s_declared_rad_per_s_is_refused(tmp_path, capsys):
    rec = _sway()
    rec[["gyr_x", "gyr_y", "gyr_z"]] = np.degrees(rec[["gyr_x", "gyr_y", "gyr_z"]]) * 10
    _one_line_error(capsys, _csv(tmp_path, rec), "--out", tmp_path / "o", words=("deg/s",))


def test_magnetometer_times_1000_is_refused_with_the_likely_unit(tmp_path, capsys):
    rec = _sway()
    rec[["mag_x", "mag_y", "mag_z"]] *= 1000.0
    _one_line_error(capsys, _csv(tmp_path, rec), "--out", tmp_path / "o",
                    words=("mag_x..z", "geomagnetic", "nT"))


def test_one_accelerometer_spike_of_1e6_is_a_clear_error_or_dropped(tmp_path, capsys):
    rec = _sway()
    rec.loc[100, "acc_x"] = 1e6
    path = _csv(tmp_path, rec)
    _one_line_error(capsys, path, "--out", tmp_path / "o", words=("'acc_x' row 100", "400 g"))
    code, out, _ = _assess(capsys, path, "--on-invalid", "drop", "--out", tmp_path / "o")
    assert code == 0 and "999 samples" in out


def test_sisfall_out_of_range_integer_is_named_by_line(tmp_path, capsys):
    line = "   7,-255, -13,  -1,  -3,  18,  14,-996,  70;\n"
    path = tmp_path / "D01_SA01_R01.txt"
    path.write_text(line * 50 + "   7,-255, 99999,  -1,  -3,  18,  14,-996,  70;\n" + line * 10)
    _one_line_error(capsys, path, "--out", tmp_path / "o",
                    words=("line 51 column 3", "99999", "ADXL345"))


def test_too_fast_a_turn_for_the_rate_is_refused_not_a_floating_point_error(tmp_path, capsys):
    rec = _sway(seconds=10, rate_hz=10.0)
    rec.loc[50:60, "gyr_y"] = 11.0
    _one_line_error(capsys, _csv(tmp_path, rec), "--out", tmp_path / "o",
                    words=("too slow for this motion",))


# ----- the Python API -----

@pytest.mark.parametrize("acc", [np.zeros(4), np.zeros((3, 3)), [1.0, "x", 2.0], None])
def test_psm_step_with_a_badly_shaped_sample_is_a_project_error(acc):
    psm = PSM(rate_hz=100.0)
    with pytest.raises(OptionError, match=r"Sample\.acc"):
        psm.step(Sample(0.0, acc, np.zeros(3)))


def test_psm_with_a_path_as_map_is_a_project_error():
    with pytest.raises(MapFileError, match="load_map"):
        PSM(rate_hz=100.0, pmap="x.npz")


def test_psm_accepts_numpy_rates_and_refuses_bools():
    assert PSM(rate_hz=np.int64(100)).rate_hz == 100.0
    assert PSM(rate_hz=np.float32(50)).rate_hz == 50.0
    with pytest.raises(OptionError, match="finite number"):
        PSM(rate_hz=True)
    with pytest.raises(OptionError, match=">= 1"):
        PSM(rate_hz=0.5)


def test_every_project_error_is_one_type_and_a_value_error():
    from scenarios.dataset import DatasetError
    from scenarios.executors import SchedulerUnreachable
    from scenarios.variants import VariantError

    for cls in (RecordingError, MapFileError, OptionError, DatasetError, SchedulerUnreachable):
        assert issubclass(cls, PsmTestbedError) and issubclass(cls, ValueError)
    assert issubclass(VariantError, ValueError)


# ----- maps and files at the edge -----

def test_a_csv_given_as_map_is_named_not_a_pickle_message(tmp_path, capsys):
    rec = _csv(tmp_path, _sway())
    err = _one_line_error(capsys, rec, "--map", rec, "--out", tmp_path / "o",
                          words=("not an .npz map",))
    assert "pickle" not in err


@pytest.mark.parametrize(("edit", "words"), [
    ({"sources": []}, None),
    ({"n_theta": None}, "n_theta=None"),
    ("list", "must be a JSON object"),
])
def test_maps_with_odd_metadata(tmp_path, capsys, edit, words):
    from psm.default_map import load_default_map

    base = load_default_map()
    meta = ["a", "list"] if edit == "list" else {**base.metadata, **edit}
    path = tmp_path / "odd.npz"
    np.savez(path, probability=base.probability, counts=base.counts,
             metadata=np.array(json.dumps(meta)))
    rec = _csv(tmp_path, _sway())
    if words is None:  # an empty source list is legal: assess says so
        code, out, _ = _assess(capsys, rec, "--map", path, "--out", tmp_path / "o")
        assert code == 0 and "(no sources listed) (0 recordings)" in out
    else:
        _one_line_error(capsys, rec, "--map", path, "--out", tmp_path / "o", words=(words,))
        with pytest.raises(MapFileError):
            load_map(path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode")
def test_unreadable_input_is_named(tmp_path, capsys):
    path = _csv(tmp_path, _sway())
    path.chmod(0)
    _one_line_error(capsys, path, "--out", tmp_path / "o", words=("not readable",))


def test_unreadable_input_check_runs_for_root_too(tmp_path, monkeypatch):
    """(root bypasses modes, so the check is exercised through os.access)"""
    path = _csv(tmp_path, _sway())
    monkeypatch.setattr(os, "access", lambda p, mode: Path(p) != path)
    with pytest.raises(RecordingError, match="not readable"):
        load_csv(path)


def test_binary_garbage_as_csv_is_a_clear_error(tmp_path, capsys):
    path = tmp_path / "rec.csv"
    path.write_bytes(bytes(range(256)) * 20)
    _one_line_error(capsys, path, "--out", tmp_path / "o")


@pytest.mark.parametrize("where", ["file", "proc", "under-file"])
def test_out_that_cannot_be_a_folder_fails_before_any_work(tmp_path, capsys, where):
    path = _csv(tmp_path, _sway())
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    out = {"file": blocker, "proc": Path("/proc/psm-out"), "under-file": blocker / "o"}[where]
    _one_line_error(capsys, path, "--out", out, words=("--out",))
    assert blocker.read_text() == "x"


def test_build_map_figure_into_a_missing_folder_fails_before_writing_the_map(tmp_path, capsys):
    code = main(["build-map", "--sisfall-dir", str(tmp_path), "--out", str(tmp_path / "m.npz"),
                 "--figure", str(tmp_path / "missing" / "m.png")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "--figure" in err and "does not exist" in err
    assert not (tmp_path / "m.npz").exists()


# ----- outputs as one set -----

def test_assess_writes_csv_and_parquet_as_one_set(tmp_path):
    path = _csv(tmp_path, _sway())
    assert main(["assess", str(path), "--out", str(tmp_path / "o")]) == 0
    assert {p.name for p in (tmp_path / "o").iterdir()} == OUTPUTS
    csv = pd.read_csv(tmp_path / "o" / "psm_output.csv")
    pq = pd.read_parquet(tmp_path / "o" / "psm_output.parquet")
    assert len(csv) == len(pq) == 1000
    assert np.allclose(csv["E_theta"], pq["E_theta"], rtol=1e-12)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_failure_during_a_rerun_leaves_the_earlier_set_untouched(tmp_path, monkeypatch):
    import psm.__main__ as cli

    path = _csv(tmp_path, _sway())
    assert main(["assess", str(path), "--out", str(tmp_path / "o")]) == 0
    before = {p.name: p.read_bytes() for p in (tmp_path / "o").iterdir()}

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cli, "plot_assessment", broken)
    assert main(["assess", str(path), "--rate-hz", "100", "--out", str(tmp_path / "o")]) == 1
    assert {p.name: p.read_bytes() for p in (tmp_path / "o").iterdir()} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_users_file_in_the_output_folder_is_kept_or_refused(tmp_path, capsys):
    path = _csv(tmp_path, _sway())
    out = tmp_path / "o"
    assert main(["assess", str(path), "--out", str(out)]) == 0
    (out / "notes.txt").write_text("mine")
    _one_line_error(capsys, path, "--out", out, words=("notes.txt", "--overwrite"))
    assert main(["assess", str(path), "--out", str(out), "--overwrite"]) == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert {p.name for p in out.iterdir()} == OUTPUTS | {"notes.txt"}


def test_output_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        with output_folder(tmp_path / "o", command="test") as tmp:
            (tmp / "a.txt").write_text("x")
            import tempfile

            fd, _ = tempfile.mkstemp(dir=tmp)  # created 0600, opened up on commit
            os.close(fd)
    finally:
        os.umask(old)
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in (tmp_path / "o").iterdir()}
    assert set(modes.values()) == {0o644}
    assert stat.S_IMODE((tmp_path / "o").stat().st_mode) == 0o755


def test_a_killed_runs_hidden_folder_is_removed_by_the_next_run(tmp_path):
    stale = tmp_path / ".o.tmp-999999999-abc"
    stale.mkdir()
    (stale / "psm_output.csv").write_text("half")
    with output_folder(tmp_path / "o", command="test") as tmp:
        (tmp / "a.txt").write_text("x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


# ----- any recording: Parquet, body options, long files in chunks -----

def test_chunked_assess_equals_one_psm_run(tmp_path):
    rec = violent_swing_recording(rate_hz=100.0, rng=np.random.default_rng(0))
    path = _csv(tmp_path, rec)
    assert main(["assess", str(path), "--out", str(tmp_path / "o"), "--chunk-rows", "137",
                 "--rate-hz", "100"]) == 0
    out = pd.read_parquet(tmp_path / "o" / "psm_output.parquet")
    ref = PSM(rate_hz=100.0).run(pd.read_csv(path))
    for col in ref.columns:
        if not col.startswith("level_"):
            assert np.array_equal(out[col].to_numpy(), ref[col].to_numpy()), col
    known = out["level_theta"].astype(str) != UNKNOWN
    assert (out.loc[known, "level_omega"].astype(str).to_numpy()
            == ref.loc[known, "level_omega"].astype(str).to_numpy()).all()


def test_body_parameters_by_option(tmp_path):
    path = _csv(tmp_path, _sway())
    assert main(["assess", str(path), "--out", str(tmp_path / "o"), "--mass-kg", "31.5",
                 "--trunk-length-m", "0.3", "--trunk-radius-m", "0.15"]) == 0
    params = json.loads((tmp_path / "o" / "summary.json").read_text())["params"]
    assert (params["m_b"], params["l_b"], params["r_b"]) == (31.5, 0.3, 0.15)
    assert main(["assess", str(path), "--out", str(tmp_path / "p"), "--participant", "p2"]) == 0
    from sim.participants import get_participant

    p2 = get_participant("p2")
    params = json.loads((tmp_path / "p" / "summary.json").read_text())["params"]
    assert (params["m_b"], params["l_b"]) == (p2.m_b, p2.l_b)


def test_bad_body_options_are_one_line(tmp_path, capsys):
    path = _csv(tmp_path, _sway())
    with pytest.raises(SystemExit) as exc:
        main(["assess", str(path), "--mass-kg", "-3"])
    assert exc.value.code == 2 and "--mass-kg" in capsys.readouterr().err
    _one_line_error(capsys, path, "--participant", "p9", "--out", tmp_path / "o",
                    words=("p9", "p1"))


def test_a_recording_that_is_frozen_throughout_gets_verdict_unknown_never_safe(tmp_path,
                                                                               capsys):
    from psm.synthetic_recordings import static_recording

    path = _csv(tmp_path, static_recording(seconds=5.0, rate_hz=100.0))  # one value repeated
    code, out, _ = _assess(capsys, path, "--out", tmp_path / "o")
    assert code == 0 and "assessed 0 of 500 samples" in out
    assert "verdict: unknown" in out and "flagged" not in out
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["verdict"] == "unknown" and s["shares"]["flagged"]["any"] is None
    assert s["shares"]["theta"]["high"] is None
