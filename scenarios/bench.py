"""``python -m scenarios.bench``: how fast each stage runs, on this machine, in one process.

Prints, for the same participant model in one run (one core; wall-clock timings are printed, never
written into any result file), each figure beside the reference it is a ratio to, measured in the
same process so the ratio holds on a busy machine (the load average is printed):

* raw ``mj_step`` steps/s of the scene: (i) ``mujoco.mj_step(m, d, nstep)`` from the trial's
  start (the C loop, controls held), and (ii) a Python loop of ``mj_step`` replaying the trial's
  scripted controls and pelvis target, nothing else (the physics cost of the motion itself);
* the testbed's simulation (``sim.trial.simulate_trial``, physics steps of the trial and, when
  perturbed, of its twin) as its overhead over (ii);
* sensor samples/s (``sim.bno055.simulate``);
* the PSM, batch (``PSM.run``) and streaming (``PSM.step`` per sample), each as a ratio to the
  orientation filter alone on the same samples (VQF's compiled ``updateBatch``, and
  ``VQF.update`` per sample from Python), and the compiled kernel alone;
* the end-to-end real-time factor (recorded seconds per wall-clock second) for one trial and for a
  small benchmark (``scenarios.benchmark`` trials, PSM + baselines, one worker);
* peak memory: the process's maximum resident set (``resource.getrusage``) and the peak Python
  allocation (``tracemalloc``) of streaming the PSM over a recording and over the same recording
  4 times as long (flat when streaming holds no history);
* with ``--cold``: the first ``python -m scenarios.run --speed fast --perturb`` with an empty numba
  cache against the same command run again (cold start, in subprocesses).

Targets (``docs/performance.md``): ``simulate_trial`` within +25 % of the replay (ii); the PSM at
>= 1,000,000 samples/s in batch and >= 150,000 streaming; end to end >= 200x real time clean and
>= 150x perturbed; cold start <= 5 s over warm; memory flat in trial length when streaming.
"""

from __future__ import annotations

import argparse
import gc
import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from dataclasses import dataclass

import mujoco
import numpy as np
import pandas as pd

from psm.io import recording_arrays
from psm.kernel import N_OUT, psm_run_kernel
from psm.model import PSM, Sample
from scenarios.benchmark import BenchmarkConfig, run_benchmark
from scenarios.cli import add_common_options, stage_progress
from scenarios.executors import ExecutorConfig
from scenarios.pipeline import evaluate_recording, psm_for_recording
from sim import names as N
from sim.bno055 import preset, simulate
from sim.motions import SPEEDS, plan_motion
from sim.participants import PARTICIPANTS, get_participant
from sim.recording import record
from sim.seeding import stream
from sim.trial import TrialKey, simulate_trial
from sim.world import World, build_model


@dataclass(frozen=True)
class Timing:
    """``count`` items processed in ``seconds`` of wall-clock time."""

    count: float
    seconds: float

    @property
    def rate(self) -> float:
        return self.count / self.seconds


def _best_of(repeats: int, fn) -> float:
    """Shortest wall-clock time (s) of ``repeats`` calls of ``fn`` (less noise from other load)."""
    best = float("inf")
    for _ in range(repeats):
        gc.collect()
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def raw_step_rates(key: TrialKey, repeats: int) -> tuple[Timing, Timing]:
    """(C-loop ``mj_step`` with controls held, Python replay of the scripted controls)."""
    participant = get_participant(key.participant)
    model = build_model(participant)
    plan = plan_motion(participant, key.speed, stream(key.seed_sequence(), "motion"),
                       dt=model.opt.timestep)
    world = World(model, plan)  # reset() settles the first posture: the trial's start state
    start = world.data
    n = world.n_intervals * world.substeps
    data = mujoco.MjData(model)
    mocap = int(model.body_mocapid[model.body(N.PELVIS_TARGET).id])

    def restore() -> None:
        mujoco.mj_copyData(data, model, start)

    def c_loop() -> None:
        mujoco.mj_step(model, data, nstep=n)

    ctrl, pos, quat = plan.ctrl[:n], plan.pelvis_pos[:n], plan.pelvis_quat[:n]

    def replay() -> None:
        for i in range(n):
            data.ctrl[:] = ctrl[i]
            data.mocap_pos[mocap] = pos[i]
            data.mocap_quat[mocap] = quat[i]
            mujoco.mj_step(model, data)

    times = []
    for loop in (c_loop, replay):
        best = float("inf")
        for _ in range(repeats):
            restore()
            best = min(best, _best_of(1, loop))
        times.append(Timing(n, best))
    return times[0], times[1]


def stream_arrays(frame: pd.DataFrame) -> tuple[np.ndarray, ...]:
    """(t s, acc m/s², gyr rad/s, mag µT) arrays of a recording, for :func:`psm_streaming`."""
    return (frame["t"].to_numpy(), frame[["acc_x", "acc_y", "acc_z"]].to_numpy(),
            frame[["gyr_x", "gyr_y", "gyr_z"]].to_numpy(),
            frame[["mag_x", "mag_y", "mag_z"]].to_numpy())


def psm_streaming(psm: PSM, arrays: tuple[np.ndarray, ...]) -> None:
    """Feed the samples to ``psm`` one at a time, keeping only the latest estimate."""
    t, acc, gyr, mag = arrays
    psm.reset()
    for i in range(len(t)):
        psm.step(Sample(t[i], acc[i], gyr[i], mag[i]))


def repeat_recording(frame: pd.DataFrame, times: int) -> pd.DataFrame:
    """The measured columns of ``frame`` played ``times`` times in a row (time continued)."""
    cols = ["t", "acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z", "mag_x", "mag_y", "mag_z"]
    base = frame[cols]
    t = base["t"].to_numpy()
    period = t[-1] - t[0] + float(np.median(np.diff(t)))
    parts = [base.assign(t=t + k * period) for k in range(times)]
    return pd.concat(parts, ignore_index=True)


def streaming_peak_bytes(psm: PSM, frame: pd.DataFrame) -> int:
    """Peak Python allocation (bytes, tracemalloc) while streaming ``frame`` through ``psm``,
    beyond the input arrays (extracted before the measurement starts)."""
    arrays = stream_arrays(frame)
    gc.collect()
    tracemalloc.start()
    tracemalloc.reset_peak()
    base, _ = tracemalloc.get_traced_memory()
    psm_streaming(psm, arrays)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak - base


def vqf_rates(psm: PSM, frame: pd.DataFrame, repeats: int) -> tuple[float, float]:
    """(s for VQF's compiled ``updateBatch``, s for ``VQF.update`` + ``getQuat9D`` +
    ``getBiasEstimate`` per sample from Python) on the samples of ``frame``, with the PSM's own
    filter settings: the orientation filter alone, the reference the PSM is measured against."""
    from vqf import VQF

    arrays = recording_arrays(frame)
    cfg = psm.orientation_config
    ts = 1.0 / psm.rate_hz

    def make() -> VQF:
        return VQF(ts, -1.0, 1.0 / min(cfg.mag_rate_hz, psm.rate_hz), tauAcc=cfg.tau_acc_s)

    gyr, acc, mag = arrays.gyr, arrays.acc, arrays.mag

    def batch() -> None:
        make().updateBatch(gyr, acc, mag)

    def stream() -> None:
        v = make()
        for k in range(len(gyr)):
            v.update(gyr[k], acc[k], mag[k])
            v.getQuat9D()
            v.getBiasEstimate()

    return _best_of(repeats, batch), _best_of(repeats, stream)


def kernel_seconds(psm: PSM, frame: pd.DataFrame, repeats: int) -> float:
    """s for the compiled kernel alone (``psm.kernel.psm_run_kernel``) over ``frame``'s samples,
    the orientation filter's output given (what is left when VQF and pandas are taken away)."""
    arrays = recording_arrays(frame)
    n = len(arrays.t)
    dts = np.concatenate([[1.0 / psm.rate_hz], np.diff(arrays.t)])
    resets = np.zeros(n, dtype=np.int64)
    resets[0] = 1
    psm.reset()
    quats, rates = psm._orientation.batch(arrays.gyr, arrays.acc, arrays.mag, dts)
    out = np.empty((n, N_OUT))

    def run() -> None:
        psm.reset()
        psm_run_kernel(quats, rates, arrays.acc, dts, resets, psm._params, psm._pmap,
                       psm._lowpass, psm._basis, psm._weight, psm.state.vector, out)

    return _best_of(repeats, run)


def cold_and_warm_seconds() -> tuple[float, float]:
    """Wall-clock s of ``python -m scenarios.run --speed fast --perturb`` with an empty numba
    cache (a fresh install's first run), then the same again with the cache it left."""
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "numba"))
        for k in range(2):
            cmd = [sys.executable, "-m", "scenarios.run", "--speed", "fast", "--perturb",
                   "--out", os.path.join(tmp, f"run{k}"), "--no-progress", "-q"]
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
            times.append(time.perf_counter() - t0)
    return times[0], times[1]


BENCH_STAGES: tuple[str, ...] = ("warm-up", "raw mj_step", "simulation", "sensor", "psm",
                                  "end to end", "small benchmark", "memory", "cold start")
"""What the progress bar names, in order."""


def max_rss_mb() -> float:
    """The process's maximum resident set so far, MB (Linux reports kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv: list[str] | None = None) -> int:
    from psm.errors import run_command

    return run_command(_main, argv, prog="scenarios.bench")


def _main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m scenarios.bench",
        description="Stage-by-stage speed and memory of the testbed on this machine (one core).")
    parser.add_argument("--participant", default="p1", choices=list(PARTICIPANTS),
                        help="participant preset whose model and trial are timed (default p1)")
    parser.add_argument("--speed", default="medium", choices=list(SPEEDS),
                        help="motion speed of the timed trial (default medium)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="timing repeats, the best is reported (default 3)")
    parser.add_argument("--bench-trials", type=int, default=1,
                        help="trials per speed of the small benchmark, one participant, clean "
                             "and perturbed (default 1)")
    parser.add_argument("--cold", action="store_true",
                        help="also time a first run with an empty numba cache against a warm "
                             "one (two subprocesses of scenarios.run, about 30 s)")
    parser.add_argument("--many-trials", type=int, default=1, metavar="N",
                        help="trials per participant and speed of the many-trials rows (1 vs "
                             "2 workers, pool vs Dask, memory per worker; 0: skip; default 1)")
    add_common_options(parser, progress=True)
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.bench_trials < 1 or args.many_trials < 0:
        print("error: --repeats and --bench-trials must be positive integers, --many-trials "
              ">= 0", file=sys.stderr)
        return 2
    key = TrialKey(participant=args.participant, speed=args.speed, seed=0, trial=0)
    pkey = TrialKey(participant=args.participant, speed=args.speed, seed=0, trial=0,
                    perturb=True)
    load = os.getloadavg()
    print(f"scenarios.bench: participant {key.participant}, speed {key.speed}, one process; "
          f"best of {args.repeats}; MuJoCo {mujoco.__version__}; load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")

    with stage_progress(BENCH_STAGES, enabled=not args.no_progress,
                        desc="bench") as stage:
        stage("warm-up")
        # warm up compiled code (numba caches, model building) outside the timings
        warm = simulate_trial(TrialKey(participant=args.participant, speed="fast"))
        evaluate_recording(record(warm, "bno055"))

        stage("raw mj_step")
        c_loop, replay = raw_step_rates(key, args.repeats)
        stage("simulation")
        trial = simulate_trial(key)
        steps = len(trial.truth)
        t_sim = _best_of(args.repeats, lambda: simulate_trial(key))
        t_psim = _best_of(args.repeats, lambda: simulate_trial(pkey))
        duration = trial.duration_s
        overhead = (t_sim - replay.seconds) / replay.seconds

        stage("sensor")
        config = preset("bno055")
        samples = simulate(trial.truth, config, stream(key.seed_sequence(), "sensor"))
        t_sensor = _best_of(args.repeats, lambda: simulate(trial.truth, config,
                                                             stream(key.seed_sequence(), "sensor")))
        stage("psm")
        rec = record(trial, "bno055")
        n_rec = len(rec.frame)
        psm = psm_for_recording(rec)
        t_batch = _best_of(args.repeats, lambda: psm.run(rec.frame))
        arrays = stream_arrays(rec.frame)
        t_stream = _best_of(args.repeats, lambda: psm_streaming(psm, arrays))
        t_vqf_batch, t_vqf_stream = vqf_rates(psm, rec.frame, args.repeats)
        t_kernel = kernel_seconds(psm, rec.frame, args.repeats)

        stage("end to end")
        def end_to_end(k: TrialKey) -> None:
            evaluate_recording(record(simulate_trial(k), "bno055"))

        t_e2e = _best_of(args.repeats, lambda: end_to_end(key))
        t_pe2e = _best_of(args.repeats, lambda: end_to_end(pkey))
        stage("small benchmark")
        bench_cfg = BenchmarkConfig(participants=(args.participant,), trials=args.bench_trials)
        t0 = time.perf_counter()
        scores = run_benchmark(bench_cfg, ExecutorConfig(workers=1), progress=False).scores
        t_bench = time.perf_counter() - t0
        recorded_s = sum(s.duration_s for s in scores if s.detector == "psm")

        stage("memory")
        long_frame = repeat_recording(rec.frame, 4)
        peak1 = streaming_peak_bytes(psm, rec.frame)
        peak4 = streaming_peak_bytes(psm, long_frame)
        stage("cold start")
        cold = cold_and_warm_seconds() if args.cold else None

    rows = [
        ("raw mj_step, C loop (controls held)", f"{c_loop.rate:,.0f} steps/s", ""),
        ("raw mj_step, Python replay of the script", f"{replay.rate:,.0f} steps/s",
         f"{steps} steps = {duration:.1f} s simulated"),
        ("testbed simulation (simulate_trial, clean)", f"{steps / t_sim:,.0f} steps/s",
         f"overhead over the replay: {100 * overhead:+.0f} % (target <= +25 %)"),
        ("testbed simulation, perturbed (with its twin)", f"{duration / t_psim:.1f}x real time",
         f"clean: {duration / t_sim:.1f}x real time"),
        ("sensor (sim.bno055.simulate)", f"{len(samples.t) / t_sensor:,.0f} samples/s",
         f"{steps / t_sensor:,.0f} truth samples/s in"),
        ("PSM streaming (PSM.step)", f"{n_rec / t_stream:,.0f} samples/s",
         f"{t_stream / t_vqf_stream:.1f}x the time of VQF.update alone "
         f"({n_rec / t_vqf_stream:,.0f} samples/s); target 150,000"),
        ("PSM batch (PSM.run)", f"{n_rec / t_batch:,.0f} samples/s",
         f"{t_batch / t_vqf_batch:.1f}x the time of VQF.updateBatch alone "
         f"({n_rec / t_vqf_batch:,.0f} samples/s); target 1,000,000"),
        ("PSM compiled kernel alone", f"{n_rec / t_kernel:,.0f} samples/s",
         f"{100 * t_kernel / t_batch:.0f} % of PSM.run; the rest: VQF, checks, DataFrame"),
        ("end to end, one clean trial", f"{duration / t_e2e:.1f}x real time",
         f"simulate + record + PSM + baselines + scoring; {t_e2e / replay.seconds:.2f}x the "
         "replay's time (target >= 200x real time)"),
        ("end to end, one perturbed trial", f"{duration / t_pe2e:.1f}x real time",
         f"with the twin for the labels; {t_pe2e / replay.seconds:.2f}x the replay's time "
         "(target >= 150x)"),
        (f"end to end, small benchmark ({len(bench_cfg.keys())} trials)",
         f"{recorded_s / t_bench:.1f}x real time", f"{recorded_s:.0f} s recorded in "
         f"{t_bench:.1f} s, one worker"),
        ("peak memory, process (max RSS)", f"{max_rss_mb():.0f} MB", ""),
        ("peak Python allocation streaming 1x", f"{peak1 / 1024:.0f} KiB",
         f"{n_rec} samples"),
        ("peak Python allocation streaming 4x", f"{peak4 / 1024:.0f} KiB",
         f"{len(long_frame)} samples; ratio {peak4 / max(peak1, 1):.2f} (flat: ~1)"),
    ]
    if cold is not None:
        rows.append(("cold start: first scenarios.run --speed fast --perturb",
                     f"{cold[0]:.1f} s", f"warm {cold[1]:.1f} s: {cold[0] - cold[1]:+.1f} s "
                     "(empty numba cache; target <= +5 s)"))
    w = max(len(r[0]) for r in rows)
    v = max(len(r[1]) for r in rows)
    for name, value, note in rows:
        print(f"  {name:<{w}}  {value:>{v}}  {note}")
    print("  (tracemalloc counts Python allocations only; the 4x recording itself is held "
          "outside the measured interval)")
    if args.many_trials:
        print_rows(many_trials_rows(args.many_trials))
    return 0


# ----- many trials: 2 workers against 1, the local pool against Dask, memory per worker -----

MANY_TRIALS_PARTICIPANTS: tuple[str, ...] = tuple(PARTICIPANTS)
"""Participants of the many-trials benchmark (every one: each worker builds every model)."""


def process_memory_mb() -> dict[str, float]:
    """MB of this process now: resident (``rss``), unique to it (``uss``: what ending it frees)
    and proportional (``pss``: shared pages split between the processes sharing them)."""
    import psutil

    info = psutil.Process().memory_full_info()
    return {k: getattr(info, k) / 1e6 for k in ("rss", "uss", "pss")}


def imports_memory(_: object = None) -> dict[str, float | str]:
    """In a fresh worker: :func:`process_memory_mb` after importing what a benchmark task needs
    (nothing run), and where the package was imported from."""
    import scenarios.benchmark

    return {**process_memory_mb(), "pid": os.getpid(), "module": scenarios.benchmark.__file__}


def pair_memory(task) -> dict[str, float | str]:
    """``scenarios.benchmark.evaluate_pair(task)``, then :func:`process_memory_mb` of the
    process that ran it, its pid and where the package was imported from."""
    import scenarios.benchmark

    scenarios.benchmark.evaluate_pair(task)
    return {**process_memory_mb(), "pid": os.getpid(), "module": scenarios.benchmark.__file__}


def many_trials_rows(trials: int, rounds: int = 2) -> list[tuple[str, str, str]]:
    """The many-trials rows of the bench: ``scenarios.benchmark.run_benchmark`` of every
    participant and speed, ``trials`` each (clean and perturbed), on 1 worker, on 2 (this
    process and one spawned worker, ``scenarios.executors``) and on a Dask ``LocalCluster`` of 2
    single-threaded worker processes; ``rounds`` rounds in alternating order (1, 2, Dask, then
    Dask, 2, 1, ...) so that the ratios are taken in the same minutes; and the memory of a
    worker (after its imports alone, and after two trial pairs)."""
    from scenarios.executors import run_tasks

    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - the cluster extra is not installed
        Client = LocalCluster = None

    cfg = BenchmarkConfig(participants=MANY_TRIALS_PARTICIPANTS, trials=trials)
    keys = cfg.keys()
    pairs = len(keys) // 2
    seconds: dict[str, list[float]] = {"1": [], "2": [], "dask": []}
    load: list[float] = []
    t0 = time.perf_counter()
    cluster = None if LocalCluster is None else LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    cluster_start = time.perf_counter() - t0
    dask_mem: list[dict[str, float]] = []
    try:
        executors = {"1": ExecutorConfig(workers=1), "2": ExecutorConfig(workers=2)}
        if cluster is not None:
            executors["dask"] = ExecutorConfig(scheduler=cluster.scheduler_address)
        for r in range(rounds):
            for name in (list(executors) if r % 2 == 0 else list(executors)[::-1]):
                load.append(os.getloadavg()[0])
                t0 = time.perf_counter()
                run_benchmark(cfg, executors[name], progress=False)
                seconds[name].append(time.perf_counter() - t0)
        if cluster is not None:
            with Client(cluster.scheduler_address) as client:
                dask_mem = list(client.run(process_memory_mb).values())
    finally:
        if cluster is not None:
            cluster.close()
    from scenarios.benchmark import BenchTask

    tasks = [BenchTask(c, p, cfg.sensor) for c, p in zip(keys[:4:2], keys[1:4:2], strict=True)]
    fresh = next(m for m in run_tasks(imports_memory, [None, None],
                                      executor=ExecutorConfig(workers=2))
                 if m["pid"] != os.getpid())
    worked = run_tasks(pair_memory, tasks, executor=ExecutorConfig(workers=2))
    spawned = [m for m in worked if m["pid"] != os.getpid()]
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    foreign = [m["module"] for m in (fresh, *worked) if not str(m["module"]).startswith(here)]
    t1, t2 = min(seconds["1"]), min(seconds["2"])
    eff = [a / (2 * b) for a, b in zip(seconds["1"], seconds["2"], strict=True)]
    dask_ratio = [d / b for d, b in zip(seconds["dask"], seconds["2"], strict=False)]
    w = spawned[0] if spawned else worked[-1]
    rows = [
        (f"many trials: benchmark of {2 * pairs} trials, 1 worker", f"{t1:.1f} s",
         "best of " + ", ".join(f"{x:.1f}" for x in seconds["1"]) + " s; load average "
         + ", ".join(f"{x:.2f}" for x in load)),
        ("many trials: 2 workers (this process + 1 spawned)", f"{t2:.1f} s",
         "efficiency t1 / (2 t2): " + ", ".join(f"{100 * e:.0f} %" for e in eff)
         + " per round (target >= 80 %)"),
        ("many trials: Dask LocalCluster, 2 worker processes",
         f"{min(seconds['dask']):.1f} s" if dask_mem else "not run",
         "time / 2-worker pool: " + ", ".join(f"{x:.2f}" for x in dask_ratio)
         + f" per round (target <= 1.10); the cluster's own start: {cluster_start:.1f} s"
         if dask_mem else "dask.distributed is not installed (pip install "
         "'psm-testbed[cluster]')"),
        ("memory of a worker after its imports (no work)", f"{fresh['uss']:.0f} MB unique",
         f"resident {fresh['rss']:.0f} MB, proportional {fresh['pss']:.0f} MB"),
        ("memory of a worker after two trial pairs", f"{w['uss']:.0f} MB unique",
         f"resident {w['rss']:.0f} MB, proportional {w['pss']:.0f} MB"
         + (f"; a Dask worker after the benchmarks: {max(m['uss'] for m in dask_mem):.0f} MB "
            f"unique, {max(m['rss'] for m in dask_mem):.0f} MB resident" if dask_mem else "")),
    ]
    if foreign:
        rows.append(("WARNING: workers imported the package from elsewhere", foreign[0],
                     "their timings are of that code"))
    return rows


def print_rows(rows: list[tuple[str, str, str]]) -> None:
    """The bench's rows as aligned columns."""
    w = max(len(r[0]) for r in rows)
    v = max(len(r[1]) for r in rows)
    for name, value, note in rows:
        print(f"  {name:<{w}}  {value:>{v}}  {note}")


if __name__ == "__main__":
    sys.exit(main())
