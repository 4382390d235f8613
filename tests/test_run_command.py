"""``python -m scenarios.run``: files, summary keys and ranges, bad input, video frames.

Two whole fast trials (one perturbed, one clean; module-scoped) plus one that fails mid-run; the
video writer is tested on two frames of a stand-in trial (rendering a whole trial is too slow).
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from scenarios import run as run_cmd
from scenarios.evaluation import psm_flags, score_trial
from scenarios.keyframes import (
    LEVEL_RGB,
    annotate_frame,
    contact_sheet,
    live_levels,
    overlay_lines,
    sheet_size,
    write_video,
)
from sim.motions import SEGMENTS, SegmentSpan
from sim.participants import get_participant
from sim.recording import read_recording

FIGURES = ("trunk.png", "sensor.png", "psm_tracking.png", "psm_errors.png", "safety_levels.png",
           "keyframes.png")
FILES = ("recording.parquet", "psm.parquet", "summary.json", "config.json", "run.json", *FIGURES,
         ".psm-testbed-output.json")  # psm.output_folder's marker: the set is complete
CONSTRAINTS = ("orientation", "velocity")


def _run(argv: list[str]) -> str:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert run_cmd.main(argv) == 0
    return buf.getvalue()


@pytest.fixture(scope="module")
def perturbed(tmp_path_factory):
    out = tmp_path_factory.mktemp("perturbed") / "fast-perturbed-0"
    printed = _run(["--speed", "fast", "--perturb", "--out", str(out)])
    return out, printed


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean") / "fast-clean-0"
    printed = _run(["--speed", "fast", "--out", str(out)])
    return out, printed


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def _check_summary_ranges(s: dict) -> None:
    for q in CONSTRAINTS:
        assert 0.0 <= s[f"success_{q}"] <= 100.0
        for rate in ("sensitivity", "specificity"):
            v = s[f"{rate}_{q}"]
            assert v is None or 0.0 <= v <= 1.0, (rate, q, v)
    assert isinstance(s["events"], list)
    assert 0 <= s["detected_events"] <= len(s["events"])
    assert s["latency_s"] is None or s["latency_s"] >= 0.0
    assert [row["segment"] for row in s["segments"]] == list(SEGMENTS)
    for row in s["segments"]:
        assert 0.0 <= row["peak_tilt_deg"] <= 180.0
        assert row["peak_omega_rad_s"] >= 0.0
        assert 0 <= row["unsafe_frames"] <= row["frames"]
        for q in CONSTRAINTS:
            share = row[f"flagged_{q}"]
            assert share is None or 0.0 <= share <= 1.0
    assert set(s["baselines"]) >= {"always_safe"}


def test_perturbed_run_writes_every_file_and_nothing_else(perturbed):
    out, _ = perturbed
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    # no temporary folder left beside it
    assert [p.name for p in out.parent.iterdir()] == [out.name]


def test_perturbed_summary_keys_and_ranges(perturbed):
    out, _ = perturbed
    s = _summary(out)
    _check_summary_ranges(s)
    assert s["key"] == {"participant": "p1", "speed": "fast", "seed": 0, "trial": 0,
                        "perturb": True}
    assert len(s["perturbations"]) >= 1
    assert len(s["events"]) == len(s["perturbations"])
    for event, pert in zip(s["events"], s["perturbations"], strict=True):
        assert event["kind"] == pert["kind"]
        assert event["onset_s"] == pytest.approx(pert["onset_s"])
        assert (event["latency_s"] is None) == (not event["detected"])
    assert s["false_alarms_per_hour"] is None  # counted on unperturbed trials only


def test_summary_agrees_with_the_written_files(perturbed):
    """Scoring psm.parquet against recording.parquet again gives the summary's numbers."""
    out, _ = perturbed
    rec = read_recording(out / "recording.parquet")
    psm = pd.read_parquet(out / "psm.parquet")
    assert len(psm) == len(rec.frame)
    flags, scored = psm_flags(psm)
    again = score_trial(rec.frame, rec.metadata, flags, scored, detector="psm").summary()
    s = _summary(out)
    for key, value in again.items():
        assert s[key] == (pytest.approx(value) if isinstance(value, float) else value), key
    # always safe: success % is the share of safe scored frames, per constraint
    for q, label in (("orientation", "unsafe_orientation"), ("velocity", "unsafe_velocity")):
        safe = ~rec.frame[label].to_numpy(dtype=bool)[scored]
        assert s["baselines"]["always_safe"][f"success_{q}"] == pytest.approx(100 * safe.mean())


def test_config_json_is_the_resolved_spec_and_run_json_what_ran_it(perturbed):
    from scenarios.spec import TrialSpec

    out, _ = perturbed
    text = (out / "config.json").read_text()
    spec = TrialSpec.from_json(text)
    assert spec.is_resolved and spec.to_json() == text  # canonical: the file is to_json()
    p1 = get_participant("p1")
    assert spec.key.speed == "fast" and spec.key.perturb is True
    assert spec.sensor.preset == "bno055" and spec.psm.map.packaged
    params = spec.resolved.params
    assert (params.m_b, params.l_b) == (p1.m_b, p1.l_b)
    assert spec.resolved.rate_hz == 100.0
    run = json.loads((out / "run.json").read_text())
    assert run["command"] == "scenarios.run" and run["package_version"]
    assert run["spec_sha256"] == spec.sha256()
    assert run["map"]["packaged_default"] is True and run["map"]["provenance"]


def test_psm_parquet_equals_run_trial_of_its_config_json(perturbed):
    """The command is a thin layer: run_trial of its config.json gives its PSM output and its
    scores bit for bit."""
    from scenarios.spec import TrialSpec, run_trial

    out, _ = perturbed
    result = run_trial(TrialSpec.from_json((out / "config.json").read_text()))
    written = pd.read_parquet(out / "psm.parquet")
    pd.testing.assert_frame_equal(written, result.psm_frame, check_categorical=False,
                                  check_dtype=False, check_exact=True)
    summary = json.loads((out / "summary.json").read_text())
    psm = result.score("psm").summary()
    assert json.loads(json.dumps(psm)) == {k: summary[k] for k in psm}


def test_spec_option_reproduces_a_run_and_refuses_trial_options(perturbed, tmp_path, capsys):
    out, _ = perturbed
    again = tmp_path / "again"
    with pytest.raises(SystemExit) as info:
        run_cmd.main(["--spec", str(out / "config.json"), "--speed", "slow", "--out",
                      str(again)])
    assert info.value.code == 2
    assert "drop --speed" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text('{"key": {"speed": "warp"}}')
    with pytest.raises(SystemExit):
        run_cmd.main(["--spec", str(bad), "--out", str(again)])
    assert "argument --spec: spec.key: speed must be one of" in capsys.readouterr().err


def test_figures_are_pngs_and_keyframes_has_one_tile_per_segment(perturbed):
    out, _ = perturbed
    for name in FIGURES:
        with Image.open(out / name) as img:
            assert img.format == "PNG"
            assert img.width > 300 and img.height > 300
    with Image.open(out / "keyframes.png") as img:
        assert img.size == sheet_size(len(SEGMENTS), run_cmd.FRAME_WIDTH, run_cmd.FRAME_HEIGHT)
        pixels = np.asarray(img.convert("RGB"))
    # every tile is a rendered scene, not a blank image
    w, h = run_cmd.FRAME_WIDTH, run_cmd.FRAME_HEIGHT + 28
    for i in range(len(SEGMENTS)):
        tile = pixels[(i // 5) * h + 28:(i // 5 + 1) * h, (i % 5) * w:(i % 5 + 1) * w]
        assert tile.std() > 10.0, SEGMENTS[i]


def test_printed_table_names_segments_scores_and_events(perturbed):
    _, printed = perturbed
    for seg in SEGMENTS:
        assert seg in printed
    for word in ("always_safe", "success %", "sensitivity", "specificity", "onset s"):
        assert word in printed


def test_clean_run_summary(clean):
    out, printed = clean
    s = _summary(out)
    _check_summary_ranges(s)
    assert s["key"]["perturb"] is False
    assert s["events"] == [] and s["perturbations"] == [] and s["detected_events"] == 0
    assert s["latency_s"] is None
    assert s["false_alarms_per_hour"] is not None and s["false_alarms_per_hour"] >= 0.0
    # an unperturbed trial has no unsafe frame: sensitivity is undefined, not 0 or 1
    for q in CONSTRAINTS:
        assert s[f"sensitivity_{q}"] is None
        assert s[f"specificity_{q}"] is not None
    assert "unperturbed" in printed


def _error(argv, capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        run_cmd.main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err.strip().splitlines()[-1]


@pytest.mark.parametrize("argv, words", [
    (["--speed", "warp"], ["--speed", "warp", "slow", "medium", "fast"]),
    (["--participant", "p9"], ["--participant", "p9", "p1", "p5"]),
    (["--seed", "-1"], ["--seed", ">= 0", "-1"]),
    (["--seed", "one"], ["--seed", ">= 0", "one"]),
    (["--sensor", "mpu6050"], ["--sensor", "bno055", "ideal"]),
    (["--video", "trial.avi"], ["--video", ".mp4"]),
])
def test_bad_input_gives_a_one_line_error_and_no_output(tmp_path, capsys, argv, words):
    out = tmp_path / "out"
    line = _error([*argv, "--out", str(out)], capsys)
    for word in words:
        assert word in line, (word, line)
    assert list(tmp_path.iterdir()) == []


def test_unwritable_out_under_a_regular_file(tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    line = _error(["--speed", "fast", "--out", str(blocker / "run")], capsys)
    assert "--out" in line and "file.txt" in line and "not a folder" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_existing_foreign_folder_is_not_replaced(tmp_path, capsys):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    line = _error(["--speed", "fast", "--out", str(foreign)], capsys)
    assert "--out" in line and "earlier" in line
    assert (foreign / "notes.txt").read_text() == "keep me"


def test_failure_mid_run_leaves_no_output_folder(tmp_path, monkeypatch):
    import scenarios.trial_figures as figures

    def broken(*args, **kwargs):
        raise RuntimeError("figure failed")

    monkeypatch.setattr(figures, "plot_psm_errors", broken)
    with contextlib.redirect_stdout(io.StringIO()), pytest.raises(RuntimeError, match="figure"):
        run_cmd.main(["--speed", "fast", "--out", str(tmp_path / "run")])
    assert list(tmp_path.iterdir()) == []


def test_an_earlier_run_is_replaced_but_a_file_added_to_it_is_not_deleted(perturbed, capsys):
    """Re-running into an earlier output replaces it; a user's file put into it makes the run
    refuse (before any work) unless --overwrite, which keeps the file."""
    import shutil

    out, _ = perturbed
    copy = out.parent / "copy-of-run"
    shutil.copytree(out, copy)
    (copy / "my-notes.txt").write_text("keep me")
    line = _error(["--speed", "fast", "--perturb", "--out", str(copy)], capsys)
    assert "my-notes.txt" in line and "--overwrite" in line
    assert (copy / "my-notes.txt").read_text() == "keep me"
    shutil.rmtree(copy)


def test_contact_sheet_size_and_titles():
    tiles = [np.full((20, 30, 3), 40 * i, dtype=np.uint8) for i in range(7)]
    sheet = contact_sheet(tiles, [f"tile {i}" for i in range(7)])
    assert sheet.shape[1::-1] == sheet_size(7, 30, 20) == (150, 2 * (20 + 28))
    with pytest.raises(ValueError, match="titles"):
        contact_sheet(tiles, ["one"])


def test_overlay_lines_and_annotation_colours():
    lines = overlay_lines(3.5, "put_on_shoes", ["push"], {"orientation": "high",
                                                          "velocity": "low"})
    texts = [t for t, _ in lines]
    assert "segment: put on shoes" in texts[0] and "3.50 s" in texts[0]
    assert texts[1] == "STUMBLE: push"
    assert lines[2] == ("PSM orientation: high", LEVEL_RGB["high"])
    assert lines[3] == ("PSM velocity: low", LEVEL_RGB["low"])
    rgb = np.full((120, 200, 3), 128, dtype=np.uint8)
    drawn = annotate_frame(rgb, lines)
    assert drawn.shape == rgb.shape and drawn.dtype == np.uint8
    assert (rgb == 128).all()  # the input is not modified
    assert (drawn[-10:, :] == 128).all()  # below the text band: untouched
    assert np.any(np.all(np.abs(drawn.astype(int) - LEVEL_RGB["low"]) < 30, axis=-1))


def test_live_levels_follow_the_psm_output():
    psm = pd.DataFrame({"t": [0.0, 0.01, 0.02, 0.03],
                        "warmup": [True, False, False, False],
                        "level_theta": pd.Categorical(["high", "high", "medium", "low"]),
                        "level_omega": pd.Categorical(["high", "low", "high", "high"])})
    assert live_levels(psm, -1.0) == {"orientation": "warm-up", "velocity": "warm-up"}
    assert live_levels(psm, 0.005) == {"orientation": "warm-up", "velocity": "warm-up"}
    assert live_levels(psm, 0.015) == {"orientation": "high", "velocity": "low"}
    assert live_levels(psm, 0.025) == {"orientation": "medium", "velocity": "high"}
    assert live_levels(psm, 9.0) == {"orientation": "low", "velocity": "high"}


def test_write_video_two_frames(tmp_path):
    """The video writer on a stand-in trial of two frames (25 fps, 0.04 s)."""
    import imageio.v2 as imageio
    import mujoco

    from sim.world import build_model

    model = build_model(get_participant("p1"))
    qpos0 = np.asarray(model.qpos0).copy()
    trial = SimpleNamespace(duration_s=0.04, control_dt=0.04, qpos=np.stack([qpos0, qpos0]),
                            segments=(SegmentSpan("stand", 0.0, 0.05),), perturbations=())
    assert mujoco.MjData(model).qpos.shape == qpos0.shape
    psm = pd.DataFrame({"t": [0.0, 0.03], "warmup": [False, False],
                        "level_theta": ["high", "medium"], "level_omega": ["low", "high"]})
    path = write_video(trial, model, psm, tmp_path / "v.mp4", fps=25.0, width=160, height=120)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]
    frames = imageio.mimread(path, format="FFMPEG")
    assert len(frames) == 2
    assert frames[0].shape == (120, 160, 3)


def test_corrupt_map_file_is_a_clear_error_before_any_work(tmp_path, capsys):
    bad = tmp_path / "map.npz"
    bad.write_bytes(b"not an npz")
    line = _error(["--speed", "fast", "--map", str(bad), "--out", str(tmp_path / "run")], capsys)
    assert "--map" in line and "corrupt" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.npz"]


def test_threshold_free_auc_from_the_written_files(perturbed):
    """summary.json's frame AUC of the PSM's E_θ, E_ω equals scikit-learn's on psm.parquet."""
    sklearn_metrics = pytest.importorskip("sklearn.metrics")
    out, printed = perturbed
    rec = read_recording(out / "recording.parquet")
    psm = pd.read_parquet(out / "psm.parquet")
    scored = ~psm["warmup"].to_numpy(dtype=bool)
    s = _summary(out)["threshold_free"]
    assert set(s) >= {"psm", "always_safe", "angular_speed", "tilt_change"}
    for q, col, label in (("orientation", "E_theta", "unsafe_orientation"),
                          ("velocity", "E_omega", "unsafe_velocity")):
        y = rec.frame[label].to_numpy(dtype=bool)[scored]
        expected = sklearn_metrics.roc_auc_score(y, psm[col].to_numpy()[scored])
        assert s["psm"][q]["auc"] == pytest.approx(expected, abs=1e-12)
        assert s["always_safe"][q]["auc"] == 0.5
    assert "AUC orientation" in printed


def test_parquet_outputs_match_the_documented_schemas_and_carry_provenance(perturbed):
    """recording.parquet and psm.parquet: every column typed, with its unit, as docs/datasets.md
    says; their metadata names the versions, the git revision and the resolved configuration."""
    import pyarrow.parquet as pq

    from scenarios.schema import documented_schemas, schema_differences

    out, _ = perturbed
    docs = documented_schemas((Path(__file__).resolve().parents[1] / "docs" / "datasets.md")
                              .read_text("utf-8"))
    config = json.loads((out / "config.json").read_text())
    run = json.loads((out / "run.json").read_text())
    for name, section in (("recording.parquet", "Recording"), ("psm.parquet", "PSM output")):
        schema = pq.read_schema(out / name)
        assert schema_differences(schema, docs[section]) == [], name
        meta = json.loads(schema.metadata[b"psm_testbed"])
        made_by = meta["provenance"] if name == "recording.parquet" else (
            meta["psm_output"]["run"]["provenance"])
        assert made_by == run["provenance"]
        assert {"psm_testbed", "mujoco", "numpy", "scipy", "python"} <= set(made_by["versions"])
    psm_meta = json.loads(pq.read_schema(out / "psm.parquet").metadata[b"psm_testbed"])
    assert psm_meta["psm_output"] == {"spec": config, "run": run}  # the resolved spec
