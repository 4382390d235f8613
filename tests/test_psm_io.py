"""Recording loaders: clear errors naming the column; SisFall format; gaps."""

import numpy as np
import pandas as pd
import pytest

from psm.io import RecordingError, find_gaps, load_csv, load_sisfall, validate_recording
from psm.synthetic_recordings import static_recording
from tests.shared_data import shared_dir


def _write(tmp_path, frame, name="rec.csv"):
    path = tmp_path / name
    frame.to_csv(path, index=False)
    return path


def _rec():
    return static_recording(seconds=2.0, rate_hz=50.0, rng=np.random.default_rng(0))


def test_a_good_csv_loads_with_declared_units(tmp_path):
    rec = _rec()
    deg = rec.copy()
    for c in ("gyr_x", "gyr_y", "gyr_z"):
        deg[c] = np.degrees(deg[c]) + 20.0  # deg/s, with an offset that looks like deg/s
    for c in ("acc_x", "acc_y", "acc_z"):
        deg[c] = deg[c] / 9.80665
    back = load_csv(_write(tmp_path, deg), gyro_unit="deg/s", acc_unit="g")
    assert np.allclose(back["gyr_x"], rec["gyr_x"] + np.radians(20.0))
    assert np.allclose(back["acc_z"], rec["acc_z"])


def test_missing_column_is_named(tmp_path):
    with pytest.raises(RecordingError, match="gyr_y"):
        load_csv(_write(tmp_path, _rec().drop(columns=["gyr_y"])))


def test_nan_and_inf_are_named_with_the_row(tmp_path):
    rec = _rec()
    rec.loc[17, "acc_y"] = np.nan
    with pytest.raises(RecordingError, match=r"'acc_y'.*row 17"):
        load_csv(_write(tmp_path, rec))
    rec = _rec()
    rec.loc[3, "mag_z"] = np.inf
    with pytest.raises(RecordingError, match="mag_z"):
        validate_recording(rec)


def test_nan_rows_can_be_dropped_and_become_gaps(tmp_path):
    rec = _rec()
    rec.loc[40:80, "gyr_x"] = np.nan
    back = load_csv(_write(tmp_path, rec), on_invalid="drop")
    gaps = find_gaps(back["t"].to_numpy(), max_interval_s=0.5)
    assert len(back) == len(rec) - 41 and len(gaps) == 1
    assert gaps[0].duration_s == pytest.approx(0.84)


def test_non_increasing_time_is_named(tmp_path):
    rec = _rec()
    rec.loc[10, "t"] = rec.loc[9, "t"]
    with pytest.raises(RecordingError, match=r"'t'.*row 10"):
        load_csv(_write(tmp_path, rec))


def test_gyro_in_deg_per_s_declared_as_rad_per_s(tmp_path):
    rec = _rec()
    rec["gyr_z"] = 90.0 * np.sin(rec["t"])  # deg/s values
    with pytest.raises(RecordingError, match=r"gyr_z.*deg/s"):
        load_csv(_write(tmp_path, rec))


def test_acc_in_g_declared_as_m_per_s2(tmp_path):
    rec = _rec()
    for c in ("acc_x", "acc_y", "acc_z"):
        rec[c] = rec[c] / 9.81
    with pytest.raises(RecordingError, match="look like g"):
        load_csv(_write(tmp_path, rec))


def test_empty_files(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(RecordingError, match="empty"):
        load_csv(empty)
    header = tmp_path / "header.csv"
    header.write_text("t,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z\n")
    with pytest.raises(RecordingError, match="no samples"):
        load_csv(header)
    with pytest.raises(RecordingError, match="empty"):
        validate_recording(pd.DataFrame(columns=["t"]))


def test_bad_unit_option(tmp_path):
    with pytest.raises(RecordingError, match="gyro_unit"):
        load_csv(_write(tmp_path, _rec()), gyro_unit="rpm")


def test_sisfall_format_errors(tmp_path):
    bad = tmp_path / "D01_X_R01.txt"
    bad.write_text("1,2,3;\n")
    with pytest.raises(RecordingError, match="line 1"):
        load_sisfall(bad)


SHARED = shared_dir()


@pytest.mark.skipif(SHARED is None, reason="shared/data/sisfall not found (set PSM_SHARED_DIR)")
def test_sisfall_loader_on_the_real_excerpt():
    rec = load_sisfall(SHARED / "data" / "sisfall" / "SA01" / "D07_SA01_R01.txt")
    assert len(rec) == 2400
    assert np.allclose(np.diff(rec["t"]), 0.005)
    # standing at the start: +g on the remapped body z axis (sensor −y), within 5 %
    acc0 = rec[["acc_x", "acc_y", "acc_z"]].iloc[:200].mean().to_numpy()
    assert acc0[2] == pytest.approx(9.81, rel=0.05) and abs(acc0[0]) < 0.5
    assert rec[["gyr_x", "gyr_y", "gyr_z"]].abs().max().max() < 2000 * np.pi / 180
