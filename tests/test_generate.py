"""scenarios.generate: determinism across executors, resumption, bad input."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scenarios.dataset import (
    MANIFEST_FILE,
    REQUEST_FILE,
    TRIALS_DIR,
    DatasetError,
    check_dataset,
)
from scenarios.executors import ExecutorConfig, SchedulerUnreachable
from scenarios.generate import (
    GenerateRequest,
    generate,
    main,
    perturbed_trials,
    plan_trials,
)
from sim.recording import read_recording

REPO = Path(__file__).resolve().parents[1]
REQUEST = GenerateRequest(participants=("p1",), speeds=("fast",), trials=3, perturb_share=0.5,
                          seed=7)


def _files(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / TRIALS_DIR).glob("*.parquet"))}


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("gen") / "serial"
    manifest = generate(out, REQUEST, ExecutorConfig(workers=1), progress=False)
    return out, manifest


def test_dataset_is_complete_and_verifies(serial):
    out, manifest = serial
    assert check_dataset(out) == manifest
    names = [e["file"] for e in manifest["files"]]
    assert names == sorted(f"p1-fast-s7-t{i:03d}-{k}.parquet" for i, k in
                           zip(range(3), ["perturbed" if key.perturb else "clean"
                                          for key in plan_trials(REQUEST)], strict=True))
    assert sum(e["perturb"] for e in manifest["files"]) == round(0.5 * 3)
    for e in manifest["files"]:
        rec = read_recording(out / TRIALS_DIR / e["file"])
        assert len(rec.frame) == e["rows"] > 1000
        assert rec.metadata["key"]["perturb"] == e["perturb"]
        assert bool(rec.metadata["perturbations"]) == e["perturb"]
        assert rec.metadata["sensor_preset"] == "bno055"
    assert manifest["request"]["seed"] == 7 and manifest["request"]["trials"] == 3


def test_two_workers_give_byte_identical_files(serial, tmp_path):
    out, manifest = serial
    other = tmp_path / "pool"
    m2 = generate(other, REQUEST, ExecutorConfig(workers=2), progress=False)
    assert m2 == manifest
    assert _files(other) == _files(out)
    assert (other / MANIFEST_FILE).read_bytes() == (out / MANIFEST_FILE).read_bytes()


def test_dask_local_cluster_gives_byte_identical_files(serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    out, manifest = serial
    other = tmp_path / "dask"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        m2 = generate(other, REQUEST, ExecutorConfig(scheduler=cluster.scheduler_address),
                      progress=False)
    assert m2 == manifest
    assert _files(other) == _files(out)


def test_perturbed_choice_is_a_function_of_the_trial_not_the_order():
    chosen = perturbed_trials(7, "p1", "fast", 10, 0.3)
    assert len(chosen) == 3
    assert chosen == perturbed_trials(7, "p1", "fast", 10, 0.3)
    assert perturbed_trials(7, "p1", "fast", 10, 0.0) == frozenset()
    assert perturbed_trials(7, "p1", "fast", 10, 1.0) == frozenset(range(10))
    # another participant draws its own trials
    others = {perturbed_trials(7, p, "fast", 10, 0.3) for p in ("p1", "p2", "p3", "p4", "p5")}
    assert len(others) > 1


def test_interrupted_run_resumes_without_redoing_finished_trials(serial, tmp_path):
    out, manifest = serial
    copy = tmp_path / "resume"
    generate(copy, REQUEST, ExecutorConfig(workers=1), progress=False)
    # interruption: no manifest yet, one trial never written, a half-written temporary file
    (copy / MANIFEST_FILE).unlink()
    lost = manifest["files"][1]["file"]
    (copy / TRIALS_DIR / lost).unlink()
    (copy / TRIALS_DIR / f".tmp-{lost}-abc").write_bytes(b"half a parquet")
    kept = {e["file"]: os.stat(copy / TRIALS_DIR / e["file"]).st_mtime_ns
            for e in manifest["files"] if e["file"] != lost}
    with pytest.raises(DatasetError, match=r"no manifest\.json"):
        check_dataset(copy)  # not presented as complete
    m2 = generate(copy, REQUEST, ExecutorConfig(workers=1), progress=False)
    assert m2 == manifest
    assert _files(copy) == _files(out)
    assert not list((copy / TRIALS_DIR).glob(".tmp-*"))
    for name, mtime in kept.items():
        assert os.stat(copy / TRIALS_DIR / name).st_mtime_ns == mtime  # not redone


def test_killed_generate_process_then_rerun_gives_the_same_manifest(serial, tmp_path):
    out, _ = serial
    target = tmp_path / "killed"
    cmd = [sys.executable, "-m", "scenarios.generate", "--out", str(target), "--participants",
           "p1", "--speeds", "fast", "--trials", "3", "--seed", "7", "--workers", "2",
           "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if list((target / TRIALS_DIR).glob("*.parquet")):
                break
            time.sleep(0.02)
        assert proc.poll() is None, "generate finished before it could be killed"
        workers = _children(proc.pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    # its pool workers notice and end too (none is left orphaned)
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)]
    assert not (target / MANIFEST_FILE).exists()
    assert 1 <= len(list((target / TRIALS_DIR).glob("*.parquet"))) < 3
    assert subprocess.run(cmd, cwd=REPO, capture_output=True).returncode == 0
    assert (target / MANIFEST_FILE).read_bytes() == (out / MANIFEST_FILE).read_bytes()
    assert _files(target) == _files(out)


def _children(pid: int) -> list[int]:
    """Child processes of ``pid`` (Linux /proc; empty elsewhere)."""
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(c) for c in path.read_text().split()] if path.exists() else []


def _alive(pid: int) -> bool:
    stat = Path(f"/proc/{pid}/stat")
    try:
        return stat.read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize(("args", "message"), [
    (["--participants", "p1,p9"], "--participants: unknown p9; allowed: p1, p2, p3, p4, p5"),
    (["--speeds", "warp"], "--speeds: unknown warp; allowed: slow, medium, fast"),
    (["--trials", "0"], "--trials must be a positive integer, got 0"),
    (["--perturb-share", "1.5"], "--perturb-share must be in [0, 1], got 1.5"),
    (["--perturb-share", "-0.1"], "--perturb-share must be in [0, 1], got -0.1"),
    (["--sensor", "mpu6050"], "--sensor must be one of"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "bad"
    assert main(["--out", str(out), "--no-progress", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and message in err and "\n" not in err
    assert not out.exists()


def test_existing_non_dataset_folder_is_refused(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["--out", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "not empty and holds no dataset.json" in err and "\n" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_other_arguments_on_an_existing_dataset_are_refused(serial, capsys):
    out, _ = serial
    before = _files(out)
    assert main(["--out", str(out), "--participants", "p1", "--speeds", "fast", "--trials", "4",
                 "--seed", "7", "--no-progress"]) == 2
    assert "differing: trials" in capsys.readouterr().err
    assert _files(out) == before


def test_unreachable_scheduler_is_a_clear_error_and_leaves_no_dataset(tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "nowhere"
    cfg = ExecutorConfig(scheduler="tcp://127.0.0.1:9", connect_timeout_s=1.0)
    with pytest.raises(SchedulerUnreachable, match=r"--scheduler tcp://127\.0\.0\.1:9"):
        generate(out, REQUEST, cfg, progress=False)
    assert not out.exists()


def test_request_file_records_the_arguments(serial):
    out, _ = serial
    req = json.loads((out / REQUEST_FILE).read_text())
    assert req["participants"] == ["p1"] and req["perturb_share"] == 0.5
    assert req["seed_namespace"] == "evaluation"


def test_manifest_spec_reproduces_each_trial_file(serial):
    """The manifest's dataset spec plus an entry's key is that trial's spec: its SHA-256 is the
    entry's, and recording it again gives the file's bytes."""
    from scenarios.dataset import trial_table
    from scenarios.generate import parquet_bytes
    from scenarios.spec import TrialSpec, record_spec
    from sim.trial import TrialKey

    out, manifest = serial
    entry = manifest["files"][0]
    key = TrialKey(**{k: entry[k] for k in ("participant", "speed", "seed", "trial", "perturb")})
    spec = TrialSpec.from_dict({**manifest["resolved"]["spec"], "key": key.to_dict()}).resolve()
    assert spec.sha256() == entry["spec_sha256"]
    assert spec.sensor.preset == manifest["request"]["sensor"]
    assert parquet_bytes(trial_table(record_spec(spec))) == \
        (out / TRIALS_DIR / entry["file"]).read_bytes()
