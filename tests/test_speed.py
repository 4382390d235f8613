"""scenarios.speed (the speed report): its helpers, its lines, and the scenarios.bench alias.

Speed itself is measured by the report, never asserted by a timed test."""

import numpy as np
import pytest

from scenarios import cli, speed
from scenarios.pipeline import psm_for_recording
from scenarios.speed import Line, format_lines, repeat_recording, streaming_peak_bytes
from sim.recording import record
from sim.trial import TrialKey, simulate_trial


@pytest.fixture(scope="module")
def recording():
    return record(simulate_trial(TrialKey(participant="p1", speed="fast")), "bno055")


def test_repeated_recording_continues_time(recording):
    long = repeat_recording(recording.frame, 3)
    t = long["t"].to_numpy()
    assert len(long) == 3 * len(recording.frame)
    assert np.all(np.diff(t) > 0)
    n = len(recording.frame)
    np.testing.assert_array_equal(long["gyr_x"].to_numpy()[n:2 * n],
                                  recording.frame["gyr_x"].to_numpy())


def test_streaming_memory_is_flat_in_trial_length(recording):
    psm = psm_for_recording(recording)
    short = streaming_peak_bytes(psm, recording.frame)
    long = streaming_peak_bytes(psm, repeat_recording(recording.frame, 4))
    # a PSM that kept per-sample history would need >= 4x; 46 floats per sample alone are
    # 368 B x 6700 extra samples = 2.4 MB
    assert long < 1.5 * short + 16 * 1024


def test_choices_spelled_for_help_agree_with_the_simulation():
    from sim.motions import SPEEDS
    from sim.participants import PARTICIPANTS

    assert speed.PARTICIPANT_CHOICES == tuple(PARTICIPANTS)
    assert speed.SPEED_CHOICES == tuple(SPEEDS)


def test_the_report_has_every_issue_figure():
    """One function per line; the issue's figures are all there (each stage against the raw
    physics, the PSM against VQF, the env against simulate_trial, 2 workers against 1, cold
    against warm with --cold)."""
    names = [f.__name__ for f in speed.LINES]
    assert len(set(names)) == len(names)
    assert set(names) >= {"raw_c_loop", "raw_replay", "simulation_clean", "simulation_perturbed",
                          "sensor", "psm_streaming_line", "psm_batch_line", "psm_kernel_line",
                          "psm_floor_line", "end_to_end_clean", "end_to_end_perturbed",
                          "env_psm_off", "env_psm_on", "env_random_action", "benchmark_one_worker",
                          "benchmark_two_workers", "benchmark_against_physics",
                          "benchmark_dask", "worker_memory",
                          "streaming_memory", "process_memory"}
    assert speed.COLD_LINES == (speed.cold_start,)


def test_format_lines_aligns_columns():
    text = format_lines([Line("a", "1 x", "2x ref", "note"), Line("longer name", "100 x")])
    rows = text.splitlines()
    assert len(rows) == 2
    assert rows[0].index("1 x") + 3 == rows[1].index("100 x") + 5  # values right-aligned
    assert rows[1].endswith("100 x")


def test_bench_is_an_alias_of_speed(monkeypatch):
    import scenarios.bench as bench

    calls = []
    monkeypatch.setattr(speed, "main", lambda argv=None: calls.append(argv) or 0)
    assert bench.main(["--repeats", "2"]) == 0 and calls == [["--repeats", "2"]]
    assert bench.repeat_recording is repeat_recording
    assert cli.SUBCOMMANDS["bench"][0] == cli.SUBCOMMANDS["speed"][0] == "scenarios.speed"
    assert cli.ALIASES == {"bench": "speed"}


def test_one_measured_line_runs(recording):
    """A line function on a real (small) Measurements: the kernel line, cheap to measure."""
    m = speed.Measurements(participant="p1", speed="fast", repeats=1)
    m.__dict__["recording"] = recording  # the cached property, pre-filled
    m.__dict__["psm_batch_s"] = speed.best_of(1, lambda: m.psm.run(recording.frame))
    line = speed.psm_kernel_line(m)
    assert line.value.endswith("samples/s") and line.ratio.endswith("x PSM.run")


def test_floor_line_adds_the_pendulum_alone_to_vqf_alone(recording):
    """The floor line's parts are measured (the replayed pendulum checked against the run) and
    its figures are the sum of them."""
    m = speed.Measurements(participant="p1", speed="fast", repeats=1)
    m.__dict__["recording"] = recording
    m.__dict__["psm_batch_s"] = speed.best_of(1, lambda: m.psm.run(recording.frame))
    line = speed.psm_floor_line(m)
    floor = m.psm_pendulum_s + m.vqf_s[0]
    assert line.value == f"{m.n_samples / floor:,.0f} samples/s"
    assert 0.0 < m.psm_pendulum_s and line.ratio.endswith("x PSM.run")
    assert line.note.startswith(f"pendulum {1e9 * m.psm_pendulum_s / m.n_samples:,.0f} ns + ")


def test_one_substep_line_runs_another_integrator_schedule(recording):
    """The integrator's share: PSM.run with one ROS2 substep an interval, against the default."""
    m = speed.Measurements(participant="p1", speed="fast", repeats=1)
    m.__dict__["recording"] = recording
    m.__dict__["psm_batch_s"] = speed.best_of(1, lambda: m.psm.run(recording.frame))
    line = speed.psm_one_substep_line(m)
    assert line.value.endswith("samples/s") and line.ratio.endswith("x PSM.run")
    moved = float(line.note.split("up to ")[1].split(" rad")[0])
    assert 0.0 < moved < 1e-2  # other outputs, close to the default's


def test_simulated_physics_counts_clean_trials_whole_and_perturbed_ones_from_the_first_stumble():
    from scenarios.evaluation import EventResult, TrialScore

    def row(detector, duration, onsets=()):
        events = tuple(EventResult("trip", t, 1.0, False, None) for t in onsets)
        return TrialScore(detector, {}, duration, bool(onsets), {}, events, None)

    scores = [row("psm", 40.0), row("psm", 40.0, (25.0, 31.0)), row("psm", 30.0),
              row("psm", 30.0, (12.5,)), row("always_safe", 40.0), row("always_safe", 40.0)]
    assert speed.simulated_physics_s(scores) == 40.0 + 15.0 + 30.0 + 17.5
    assert speed.simulated_physics_s([]) == 0.0


def test_benchmark_against_physics_line(recording):
    """The 2-worker benchmark over its physics at the replay's rate, on 2 cores."""
    m = speed.Measurements(participant="p1", speed="fast", repeats=1)
    m.__dict__["trial"] = simulate_trial(TrialKey(participant="p1", speed="fast"))
    m.__dict__["raw_physics"] = (speed.Timing(1000, 0.01), speed.Timing(60_000, 1.0))
    m.__dict__["many_trials_s"] = {"2": [19.0, 18.0], "simulated_s": 1200.0}
    line = speed.benchmark_against_physics(m)
    # 1200 s x 200 Hz = 240,000 steps at 60,000 steps/s on 2 cores: 2 s; 18 s is 9x
    assert line.value == "2.0 s" and line.ratio == "9.00x physics"
    assert "0.24 M physics steps" in line.note
    m.__dict__["many_trials_s"] = {"2": [18.0]}
    assert speed.benchmark_against_physics(m).value == "not measured"
