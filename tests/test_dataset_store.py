import json

import pandas as pd
import pytest

from scenarios.dataset import (
    MANIFEST_FILE,
    DatasetError,
    atomic_write_bytes,
    check_dataset,
    open_dataset_dir,
    trial_path,
    write_manifest,
)

REQUEST = {"participants": ["p1"], "trials": 2, "seed": 0}


def _parquet_bytes(tmp_path, n):
    p = tmp_path / f"src{n}.parquet"
    pd.DataFrame({"t": range(n)}).to_parquet(p)
    return p.read_bytes()


def test_finished_files_are_kept_and_manifest_verifies(tmp_path):
    out = tmp_path / "ds"
    assert open_dataset_dir(out, REQUEST) == set()
    atomic_write_bytes(trial_path(out, "a.parquet"), _parquet_bytes(tmp_path, 3))
    (out / "trials" / ".tmp-b.parquet-x").write_bytes(b"half")  # an interrupted write
    assert open_dataset_dir(out, REQUEST) == {"a.parquet"}
    assert not list((out / "trials").glob(".tmp-*"))
    atomic_write_bytes(trial_path(out, "b.parquet"), _parquet_bytes(tmp_path, 5))
    m = write_manifest(out, REQUEST, [{"file": "b.parquet"}, {"file": "a.parquet"}])
    assert [e["file"] for e in m["files"]] == ["a.parquet", "b.parquet"]
    assert [e["rows"] for e in m["files"]] == [3, 5]
    assert check_dataset(out) == json.loads((out / MANIFEST_FILE).read_text())


def test_tampered_file_fails_the_check(tmp_path):
    out = tmp_path / "ds"
    open_dataset_dir(out, REQUEST)
    atomic_write_bytes(trial_path(out, "a.parquet"), _parquet_bytes(tmp_path, 3))
    write_manifest(out, REQUEST, [{"file": "a.parquet"}])
    atomic_write_bytes(trial_path(out, "a.parquet"), _parquet_bytes(tmp_path, 4))
    with pytest.raises(DatasetError, match="SHA-256"):
        check_dataset(out)


def test_unfinished_dataset_is_not_complete(tmp_path):
    out = tmp_path / "ds"
    open_dataset_dir(out, REQUEST)
    with pytest.raises(DatasetError, match="unfinished"):
        check_dataset(out)


def test_foreign_folder_and_other_request_are_refused(tmp_path):
    foreign = tmp_path / "photos"
    foreign.mkdir()
    (foreign / "cat.jpg").write_bytes(b"x")
    with pytest.raises(DatasetError, match="not empty"):
        open_dataset_dir(foreign, REQUEST)
    out = tmp_path / "ds"
    open_dataset_dir(out, REQUEST)
    with pytest.raises(DatasetError, match="differing: trials"):
        open_dataset_dir(out, {**REQUEST, "trials": 3})
