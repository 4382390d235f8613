"""``scenarios.spec``: the TrialSpec's round trip, canonical JSON, validation, overrides."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from psm.errors import OptionError
from scenarios.spec import MapRef, PSMSetup, SensorSpec, TrialSpec
from sim.trial import TrialKey

ROOT = Path(__file__).resolve().parents[1]


def _spec() -> TrialSpec:
    return TrialSpec(key=TrialKey("p2", "fast", 3, 1, True),
                     sensor=SensorSpec("paper-link", site="both"))


def test_round_trip_unresolved_and_resolved():
    spec = _spec()
    assert TrialSpec.from_json(spec.to_json()) == spec
    resolved = spec.resolve()
    assert resolved.resolve() is resolved
    back = TrialSpec.from_json(resolved.to_json())
    assert back == resolved
    assert back.to_json() == resolved.to_json()


def test_resolve_makes_the_rules_explicit():
    from psm.config import PSMParams
    from sim.participants import get_participant

    r = _spec().resolve().resolved
    p2 = get_participant("p2")
    assert (r.params.m_b, r.params.l_b, r.params.r_b) == (p2.m_b, p2.l_b, p2.r_b)
    assert r.params.horizon == PSMParams().horizon
    assert r.rate_hz == pytest.approx(12.0)          # the paper's 10-15 Hz polled link
    assert len(r.map_sha256) == 64
    assert r.thresholds["psm"]["orientation"] == {"flag": 0.022, "low": 0.035}
    assert r.thresholds["angular_speed"]["velocity"] == {"flag": 3.1, "low": None}
    doc = json.loads(_spec().resolve().to_json())
    assert doc["resolved"]["rate_hz"] == r.rate_hz and doc["psm"]["rate"] == "link"


def test_to_json_is_the_same_in_another_process():
    code = ("from scenarios.spec import TrialSpec, SensorSpec; from sim.trial import TrialKey; "
            "import sys; sys.stdout.write(TrialSpec(key=TrialKey('p2', 'fast', 3, 1, True), "
            "sensor=SensorSpec('paper-link', site='both')).resolve().to_json())")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True, env={"PYTHONHASHSEED": "123", "PATH": ""}).stdout
    assert out == _spec().resolve().to_json()


@pytest.mark.parametrize("make, message", [
    (lambda: SensorSpec(preset="nope"), "sensor.preset must be one of"),
    (lambda: SensorSpec(rate_hz=250.0), "sensor.rate_hz must be a number in (0, 100]"),
    (lambda: SensorSpec(site="head"), "sensor.site must be one of"),
    (lambda: PSMSetup(rate="fast"), "psm.rate must be one of link"),
    (lambda: PSMSetup(rate=0.0), "psm.rate must be a finite number"),
    (lambda: PSMSetup(score="Z"), "psm.score must be one of"),
    (lambda: TrialSpec(key="p1"), "TrialSpec.key must be a TrialKey"),
    (lambda: TrialSpec().with_overrides({"psm.params.eps_em": -1.0}), "override 'psm.params"),
    (lambda: TrialSpec().with_overrides({"psm.nope": 1}), "no field 'nope'"),
    (lambda: TrialSpec.from_json("{"), "spec: not valid JSON"),
    (lambda: TrialSpec.from_json('{"format": 99}'), "format 99 is not supported"),
    (lambda: TrialSpec.from_json('{"key": {"speed": "warp"}}'), "speed must be one of"),
    (lambda: TrialSpec.from_json('{"sensor": {"colour": 1}}'), "spec.sensor: unknown field"),
    (lambda: TrialSpec(psm=PSMSetup(map=MapRef("/no/such.npz"))).resolve(), "psm.map:"),
])
def test_bad_values_are_one_line_option_errors(make, message):
    with pytest.raises(OptionError) as info:
        make()
    assert message in str(info.value) and "\n" not in str(info.value)


def test_an_edited_resolved_part_is_refused():
    doc = json.loads(_spec().resolve().to_json())
    doc["resolved"]["rate_hz"] = 100.0
    with pytest.raises(OptionError, match="resolved does not match"):
        TrialSpec.from_dict(doc)


def test_overrides_re_resolve():
    base = TrialSpec().resolve()
    assert base.resolved.rate_hz == 100.0
    polled = base.with_overrides({"sensor.rate_hz": 25.0, "psm.params.horizon": 3})
    assert polled.resolved.rate_hz == 25.0 and polled.resolved.params.horizon == 3
    assert polled.resolved.sensor.link.mode == "poll"
    assert base.with_overrides(key=TrialKey("p3")).resolved.params.m_b != base.resolved.params.m_b
    assert base.with_overrides({}) == base


def test_run_trial_is_simulate_record_and_the_recordings_psm():
    """run_trial composes simulate_trial -> record -> the recording's PSM (psm_for_recording,
    what real recordings and the env use) -> the scoring; tests/test_checksums.py pins its
    digests. Each detector carries the thresholds the resolved spec names."""
    import pandas as pd

    from scenarios.pipeline import psm_for_recording
    from scenarios.spec import run_trial
    from sim.recording import record
    from sim.trial import simulate_trial

    key = TrialKey("p1", "fast", 0, 0, True)
    result = run_trial(TrialSpec(key=key))
    rec = record(simulate_trial(key), "bno055")
    pd.testing.assert_frame_equal(result.recording.frame, rec.frame, check_exact=True)
    assert result.recording.metadata == rec.metadata
    psm_frame = psm_for_recording(rec).run(rec.frame)
    pd.testing.assert_frame_equal(result.psm_frame, psm_frame, check_exact=True)
    assert [d.name for d in result.detectors] == list(result.spec.resolved.thresholds)
    assert [s.detector for s in result.scores] == [d.name for d in result.detectors]
    for d in result.detectors:
        t = result.spec.resolved.thresholds[d.name]
        assert {q: t[q]["flag"] for q in t} == d.thresholds


def test_run_pair_is_run_trial_of_both_keys():
    """run_pair simulates once (the perturbed trial's twin kept as the clean trial) and gives
    what two run_trial calls give, bit for bit: recordings, PSM outputs and scores."""
    import dataclasses

    import pandas as pd

    from scenarios.spec import run_pair, run_trial

    key = TrialKey("p2", "fast", 0, 1, True)
    pair = run_pair(TrialSpec(key=key))
    for got, k in zip(pair, (dataclasses.replace(key, perturb=False), key), strict=True):
        want = run_trial(TrialSpec(key=k))
        assert got.spec.to_json() == want.spec.to_json()
        pd.testing.assert_frame_equal(got.recording.frame, want.recording.frame, check_exact=True)
        assert got.recording.metadata == want.recording.metadata
        pd.testing.assert_frame_equal(got.psm_frame, want.psm_frame, check_exact=True)
        assert [s.rows() for s in got.scores] == [s.rows() for s in want.scores]


def test_calibrated_thresholds_are_scored_and_resolved():
    from scenarios.benchmark import benchmark_spec

    entry = {q: {"medium": 0.5, "low": 0.9, "fa_per_hour_medium": 1.0} for q in
             ("orientation", "velocity")}
    spec = benchmark_spec("bno055", {"detectors": {"psm": entry, "tilt_change": entry}})
    names = list(spec.resolved.thresholds)
    assert names[:2] == ["psm", "psm (calibrated)"]
    assert names[names.index("tilt_change") + 1] == "tilt_change (calibrated)"
    assert spec.resolved.thresholds["psm (calibrated)"]["velocity"] == {"flag": 0.5, "low": 0.9}
    assert TrialSpec.from_json(spec.to_json()) == spec
    with pytest.raises(OptionError, match=r"detectors\.calibration\.psm\.orientation"):
        benchmark_spec("bno055", {"detectors": {"psm": {"orientation": {"medium": 1.0}}}})


def test_overrides_of_one_part_are_one_change():
    """Raising both thresholds past each other's old value is one valid change, in any order;
    a field given twice or a part replaced whole and in pieces is refused."""
    a = TrialSpec().with_overrides({"psm.params.eps_em": 0.04, "psm.params.eps_ec": 0.05})
    b = TrialSpec().with_overrides({"psm.params.eps_ec": 0.05, "psm.params.eps_em": 0.04})
    assert a == b and (a.psm.params.eps_em, a.psm.params.eps_ec) == (0.04, 0.05)
    with pytest.raises(OptionError, match="also replaced whole"):
        TrialSpec().with_overrides({"psm.params": a.psm.params, "psm.params.horizon": 3})


def test_a_sweep_variant_is_a_set_of_spec_overrides():
    from scenarios.variants import make_variant

    v = make_variant({"horizon": 4, "bins": 0.05, "orientation": "vqf", "rate": 25.0})
    spec = v.apply(TrialSpec())
    assert v.overrides()["psm.params.eps_theta"] == 0.05
    assert (spec.psm.params.horizon, spec.psm.params.eps_omega) == (4, 0.05)
    assert spec.sensor.rate_hz == 25.0 and spec.sensor.site == "chest"
    assert spec == TrialSpec().with_overrides(v.overrides())


def test_judging_threads_do_not_share_a_psm():
    # judge() keeps one PSM per setting and thread: a PSM holds its state while it runs
    import threading

    from scenarios.spec import _batch_psm

    spec = TrialSpec(key=TrialKey("p1", "fast", 0, 0, False)).resolve()
    r = spec.resolved
    args = (r.rate_hz, r.params, spec.psm.orientation, spec.psm.map, r.map_sha256)
    here = _batch_psm(*args, threading.get_ident())
    assert _batch_psm(*args, threading.get_ident()) is here
    other = []
    t = threading.Thread(target=lambda: other.append(_batch_psm(*args, threading.get_ident())))
    t.start()
    t.join()
    assert other[0] is not here
