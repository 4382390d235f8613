"""``python -m scenarios.benchmark``: the paper's Table II from first principles, with baselines.

::

    python -m scenarios.benchmark --out bench-out            # default size
    python -m scenarios.benchmark --quick --out bench-quick  # smoke run, < 2 minutes

Every participant x speed x trial is simulated twice, without and with stumbles (``TrialKey(...,
perturb=False/True)``, evaluation seeds, ``scenarios.seeds``), recorded through the simulated
BNO055, and judged by the PSM (Table I, the participant's own ``m_b``, ``l_b``, ``r_b``, the
packaged map built by ``scenarios.build_map`` from map seeds) and by every baseline of
``scenarios.baselines`` on the same frames. Scoring is ``scenarios.evaluation``
(docs/benchmark.md). Writes into ``--out``:

* ``results.csv``: one row per trial x constraint x detector (``TrialScore.rows()``);
* ``table.md``: (a) the Table II analogue, mean success % ± standard error over trials, beside the
  paper's numbers, with (c) the baselines on the same trials; (b) per-participant success;
  (d) pooled sensitivity, specificity and balanced accuracy, event detection rate per stumble
  kind, median detection latency, and false alarms per hour on unperturbed trials;
* ``metrics.json``: threshold-free and operating-point metrics per detector and constraint
  (``scenarios.evaluation.pool_evidence``): frame ROC AUC of the continuous score against the
  twin labels, event detection against false alarms per hour as the threshold moves (read at the
  budget and integrated up to it), the operating point's sensitivity, specificity, balanced
  accuracy, false alarms per hour and event detection;
* ``table2.png``, ``participants.png``, ``events.png``, ``roc.png``,
  ``events_vs_false_alarms.png``.

With ``--calibration FILE`` (``scenarios.calibrate``) every detector the file calibrates is also
scored at its calibrated thresholds, as ``<name> (calibrated)``, beside its Table I or published
form. See docs/benchmark.md for every definition.

Each trial's clean run is its perturbed run's twin (same seed key, identical before the first
stumble), so every event detection rate is shown beside the rate at which the same detector flags
the same windows of the twin, where nothing happened: its chance level.

Nothing is cached: the results are a function of the arguments (and the code). No parameter is
calibrated here, on scored trials (``table.md`` says so and why).
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from psm.default_map import load_default_map
from psm.errors import unique_values
from psm.metrics import pooled_rate_per_hour, pooled_rates
from scenarios.baselines import SCORED_BASELINES
from scenarios.cli import (
    add_common_options,
    add_executor_options,
    add_overwrite_option,
    add_sensor_option,
    csv_list,
)
from scenarios.dataset import atomic_write_bytes
from scenarios.evaluation import (
    CALIBRATED_SUFFIX,
    CONSTRAINTS,
    EVENT_GRACE_S,
    Evidence,
    FalseAlarmBudget,
    PooledScore,
    ScoredDetector,
    TrialScore,
    baseline_detectors,
    collect_evidence,
    pool_evidence,
    psm_detector,
    score_trial,
    stumble_windows,
    with_calibration,
)
from scenarios.executors import ExecutorConfig, SchedulerUnreachable, run_tasks
from scenarios.metric_figures import curve_figures
from scenarios.pipeline import PSM_DETECTOR, EvaluationConfig, run_psm
from scenarios.seeds import EVALUATION_SEED, check_seed
from sim.bno055 import PRESET_NAMES
from sim.motions import SPEEDS
from sim.participants import PARTICIPANTS
from sim.recording import record
from sim.trial import TrialKey, simulate_pair

PAPER_TABLE_II: dict[str, dict[str, float]] = {
    "orientation": {"slow": 96.4, "medium": 91.0, "fast": 91.4},
    "velocity": {"slow": 95.8, "medium": 92.8, "fast": 92.6},
}
"""The paper's Table II, success % per constraint and speed (low / medium / high)."""

COMMAND = "scenarios.benchmark"

DEFAULT_TRIALS: int = 10
"""Trials per participant and speed (each run clean and perturbed) of the default benchmark."""

QUICK_TRIALS: int = 1
DETECTORS: tuple[str, ...] = (PSM_DETECTOR, *SCORED_BASELINES)
CONSTRAINT_TITLES = {"orientation": "orientation", "velocity": "angular velocity"}

UNCALIBRATED_NOTE = (
    "No parameter was calibrated for this benchmark, and none on scored trials. The PSM runs "
    "with Table I's values (m_b, l_b, r_b taken from each participant's body), the "
    "interpretation options and the numeric choices the paper leaves open (prediction horizon "
    "2, spectral window 32 samples) at their `psm.config.PSMParams` defaults, fixed before any "
    "trial was scored; its probability map was built by `scenarios.build_map` from map-seed "
    "trials (`scenarios.seeds.MAP_SEED`), disjoint from the evaluation seeds scored here. The "
    "baselines use their published thresholds; their hold time and windows are fixed in "
    "`scenarios.baselines.BaselineConfig`. Thresholds calibrated on calibration-seed trials "
    "(`python -m scenarios.calibrate`, `scenarios.seeds.CALIBRATION_SEED`) are scored beside "
    "these with `--calibration FILE`; none was given.")


def calibration_note(calibration: dict | None) -> str:
    """What was calibrated, on which trials (``table.md``'s calibration paragraph)."""
    if calibration is None:
        return UNCALIBRATED_NOTE
    b = calibration["budget"]
    return (f"Detectors named `... (calibrated)` use thresholds chosen by `scenarios.calibrate` "
            f"on {len(calibration['trials'])} clean trials of the calibration seed namespace "
            f"(base seed {calibration['base_seed']}, {calibration['clean_hours']:.2f} h), none "
            f"of them scored here: per detector and constraint the lowest threshold at which "
            f"false alarms stay within {b['medium_per_hour']:g} episodes per hour (the flag; "
            f"the PSM's `medium` level) and {b['low_per_hour']:g} per hour (the PSM's `low` "
            f"level). Everything else is as in the uncalibrated rows: "
            + UNCALIBRATED_NOTE.split(". ", 1)[1].rsplit(" Thresholds calibrated", 1)[0])


@dataclass(frozen=True)
class BenchmarkConfig:
    """The trials of a benchmark run.

    Attributes:
        participants, speeds: what to run (defaults: all).
        trials: trials per (participant, speed); each is run without and with stumbles.
        seed: base seed (of ``namespace``, ``scenarios.seeds``).
        sensor: ``sim.bno055`` preset.
        namespace: the seed namespace ``seed`` must lie in (``evaluation`` for scored trials,
            ``calibration`` for ``scenarios.calibrate``).
    """

    participants: tuple[str, ...] = tuple(PARTICIPANTS)
    speeds: tuple[str, ...] = SPEEDS
    trials: int = DEFAULT_TRIALS
    seed: int = EVALUATION_SEED
    sensor: str = "bno055"
    namespace: str = "evaluation"

    def __post_init__(self) -> None:
        for option, values, allowed in (("--participants", self.participants, PARTICIPANTS),
                                        ("--speeds", self.speeds, SPEEDS)):
            unique_values(values, option)
            unknown = [v for v in values if v not in allowed]
            if unknown or not values:
                raise ValueError(f"{option}: unknown {', '.join(unknown) or '(none given)'}; "
                                 f"allowed: {', '.join(allowed)}")
        if isinstance(self.trials, bool) or not isinstance(self.trials, int) or self.trials < 1:
            raise ValueError(f"--trials must be a positive integer, got {self.trials!r}")
        check_seed(self.seed, self.namespace)
        if self.sensor not in PRESET_NAMES:
            raise ValueError(f"--sensor must be one of {', '.join(PRESET_NAMES)}, "
                             f"got {self.sensor!r}")

    def keys(self) -> list[TrialKey]:
        """Every scored trial, in a fixed order."""
        return [TrialKey(participant=p, speed=s, seed=self.seed, trial=i, perturb=perturb)
                for p in self.participants for s in self.speeds for i in range(self.trials)
                for perturb in (False, True)]


@dataclass(frozen=True)
class BenchTask:
    """A trial's unperturbed and perturbed runs (same seed key: the clean run is the twin).

    ``calibration``: the content of a ``calibration.json`` (``scenarios.calibrate``), or None.
    """

    clean: TrialKey
    perturbed: TrialKey
    sensor: str
    calibration: dict | None = None


@dataclass(frozen=True)
class BenchResult:
    """Scores of one or many :class:`BenchTask`.

    Attributes:
        scores: every detector on the clean run, then on the perturbed run.
        twin_events: every detector's flags on the clean run scored at the perturbed run's
            stumble windows: how often a stumble would count as "detected" with no stumble there
            (the chance level of the event detection rate).
        evidence: every detector's continuous-score :class:`~scenarios.evaluation.Evidence`
            on the clean run (with the twin's peaks), then on the perturbed run; calibrated
            forms share their detector's evidence.
        detectors: detector name -> (name of its evidence, thresholds, low thresholds or None),
            in table order.
    """

    scores: list[TrialScore]
    twin_events: list[TrialScore]
    evidence: list[Evidence] = field(default_factory=list)
    detectors: dict[str, tuple[str, dict, dict | None]] = field(default_factory=dict)


def judge_recording(rec, calibration: dict | None = None,
                    config: EvaluationConfig | None = None
                    ) -> tuple[list[ScoredDetector], np.ndarray]:
    """The PSM (``scenarios.pipeline.run_psm``: Table I, the participant's body) and every
    baseline on ``rec`` as continuous scores at their Table I / published thresholds, each
    followed by its calibrated form when ``calibration`` has one; and the scored mask (the PSM's
    error window filled) shared by all."""
    cfg = config or EvaluationConfig()
    psm_frame = run_psm(rec, None, cfg)
    params = cfg.base_params
    detectors = [psm_detector(psm_frame, params.eps_em, params.eps_ec, PSM_DETECTOR),
                 *baseline_detectors(rec.frame, cfg.baselines, cfg.baseline)]
    return with_calibration(detectors, calibration), ~psm_frame["warmup"].to_numpy(dtype=bool)


def _base_name(name: str) -> str:
    return name.removesuffix(CALIBRATED_SUFFIX)


def evaluate_pair(task: BenchTask) -> BenchResult:
    """Simulate, record and score both runs of a trial (PSM first, then the baselines). The
    clean run is simulated once, as the perturbed run's twin (``sim.trial.simulate_pair``)."""
    clean_trial, perturbed_trial = simulate_pair(task.perturbed)
    if clean_trial.key != task.clean:
        raise ValueError(f"{task.clean} is not the twin of {task.perturbed}")
    clean = record(clean_trial, task.sensor)
    perturbed = record(perturbed_trial, task.sensor)
    clean_dets, clean_scored = judge_recording(clean, task.calibration)
    pert_dets, pert_scored = judge_recording(perturbed, task.calibration)
    scores = [score_trial(clean.frame, clean.metadata, d.flags(), clean_scored, detector=d.name)
              for d in clean_dets]
    scores += [score_trial(perturbed.frame, perturbed.metadata, d.flags(), pert_scored,
                           detector=d.name) for d in pert_dets]
    at_stumbles = {**clean.metadata, "perturbations": perturbed.metadata["perturbations"]}
    twin = [score_trial(clean.frame, at_stumbles, d.flags(), clean_scored, detector=d.name)
            for d in clean_dets]
    windows = stumble_windows(perturbed.metadata)
    evidence = [collect_evidence(clean.frame, clean.metadata, d, clean_scored, windows)
                for d in clean_dets if d.name == _base_name(d.name)]
    evidence += [collect_evidence(perturbed.frame, perturbed.metadata, d, pert_scored)
                 for d in pert_dets if d.name == _base_name(d.name)]
    detectors = {d.name: (_base_name(d.name), d.thresholds, d.low_thresholds)
                 for d in clean_dets}
    return BenchResult(scores=scores, twin_events=twin, evidence=evidence, detectors=detectors)


def run_benchmark(config: BenchmarkConfig, executor: ExecutorConfig,
                  progress: bool = True, calibration: dict | None = None) -> BenchResult:
    """Every detector's score on every trial of ``config`` (trial order), the twin events and
    the continuous-score evidence; ``calibration`` adds the calibrated detectors."""
    keys = config.keys()
    tasks = [BenchTask(c, p, config.sensor, calibration)
             for c, p in zip(keys[::2], keys[1::2], strict=True)]
    results = run_tasks(evaluate_pair, tasks, executor=executor,
                        progress="benchmark" if progress else None)
    return BenchResult(scores=[s for r in results for s in r.scores],
                       twin_events=[s for r in results for s in r.twin_events],
                       evidence=[e for r in results for e in r.evidence],
                       detectors=results[0].detectors if results else {})


def threshold_free(result: BenchResult, budget: FalseAlarmBudget
                   ) -> dict[str, dict[str, PooledScore]]:
    """detector -> constraint -> :class:`~scenarios.evaluation.PooledScore` over every trial:
    ``metrics.json``'s content (its ``.metrics``) and the curves of the figures."""
    by_name: dict[str, list[Evidence]] = {}
    for e in result.evidence:
        by_name.setdefault(e.detector, []).append(e)
    out: dict[str, dict[str, PooledScore]] = {}
    for name, (source, thresholds, low) in result.detectors.items():
        out[name] = {q: pool_evidence(by_name[source], q, thresholds[q],
                                      None if low is None else low[q], budget.medium_per_hour)
                     for q in CONSTRAINTS}
    return out


def metrics_document(pooled: dict[str, dict[str, PooledScore]]) -> dict:
    """``metrics.json``: ``{detector: {constraint: {auc, sensitivity, ...}}}``."""
    return {det: {q: p.metrics for q, p in per_q.items()} for det, per_q in pooled.items()}


# ----- aggregation (pure functions of the tidy rows) -----

def results_frame(scores: list[TrialScore]) -> pd.DataFrame:
    """The tidy ``results.csv`` rows: one per trial x constraint x detector."""
    return pd.DataFrame([row for s in scores for row in s.rows()])


def mean_se(values: pd.Series) -> tuple[float, float, int]:
    """(mean, standard error of the mean, n) of the non-missing values."""
    v = values.dropna().to_numpy(dtype=float)
    n = v.size
    if n == 0:
        return math.nan, math.nan, 0
    se = float(v.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    return float(v.mean()), se, n


def success_table(df: pd.DataFrame, by: str) -> pd.DataFrame:
    """Mean success % and its standard error per detector x constraint x ``by`` value."""
    out = []
    for (det, q, value), g in df.groupby(["detector", "constraint", by], sort=False):
        m, se, n = mean_se(g["success_percent"])
        out.append({"detector": det, "constraint": q, by: value, "mean": m, "se": se, "n": n})
    return pd.DataFrame(out)


def pooled_metrics(df: pd.DataFrame) -> pd.DataFrame:
    """Per detector x constraint: frame sensitivity / specificity / balanced accuracy pooled over
    every scored frame of every trial, unsafe-frame prevalence, and false alarms per hour on the
    unperturbed trials (episodes per scored hour, trials weighted by duration)."""
    out = []
    for (det, q), g in df.groupby(["detector", "constraint"], sort=False):
        tp, tn = g["true_positive"].sum(), g["true_negative"].sum()
        fp, fn = g["false_positive"].sum(), g["false_negative"].sum()
        sens, spec, bal = pooled_rates(tp, tn, fp, fn)
        clean = g[~g["perturb"]]
        fah = pooled_rate_per_hour(clean["false_alarms_per_hour"], clean["duration_s"])
        out.append({"detector": det, "constraint": q, "frames": int(g["n_scored"].sum()),
                    "unsafe_share": (tp + fn) / g["n_scored"].sum(),
                    **{k: math.nan if v is None else v for k, v in
                       (("sensitivity", sens), ("specificity", spec),
                        ("balanced_accuracy", bal), ("false_alarms_per_hour", fah))},
                    "clean_hours": clean["duration_s"].sum() / 3600.0})
    return pd.DataFrame(out)


def event_table(scores: list[TrialScore], twin_events: list[TrialScore] | None = None
                ) -> pd.DataFrame:
    """Per detector x stumble kind: events, detected share, median latency from onset (s), and
    the share "detected" at the same windows of the unperturbed twin (chance level)."""
    rows = [{"detector": s.detector, "kind": e.kind, "detected": e.detected,
             "latency_s": e.latency_s} for s in scores for e in s.events]
    twin = pd.DataFrame([{"detector": s.detector, "kind": e.kind, "detected": e.detected}
                         for s in twin_events or [] for e in s.events],
                        columns=["detector", "kind", "detected"])
    columns = ["detector", "kind", "events", "detected", "rate", "median_latency_s",
               "twin_rate"]
    if not rows:
        return pd.DataFrame(columns=columns)
    ev = pd.DataFrame(rows)
    out = []
    for (det, kind), g in ev.groupby(["detector", "kind"], sort=False):
        lat = g["latency_s"].dropna()
        t = twin[(twin.detector == det) & (twin.kind == kind)]["detected"]
        out.append({"detector": det, "kind": kind, "events": len(g),
                    "detected": int(g["detected"].sum()), "rate": float(g["detected"].mean()),
                    "median_latency_s": float(lat.median()) if len(lat) else math.nan,
                    "twin_rate": float(t.mean()) if len(t) else math.nan})
    return pd.DataFrame(out, columns=columns)


# ----- rendering -----

def _cell(m: float, se: float) -> str:
    if math.isnan(m):
        return "—"
    return f"{m:.1f} ± {se:.1f}" if not math.isnan(se) else f"{m:.1f}"


def _num(x: float, fmt: str = "{:.3f}") -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else fmt.format(x)


def _table_head(head: list[str]) -> list[str]:
    """The header row and separator of a Markdown table with columns ``head``."""
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]


def table2_markdown(tab: pd.DataFrame, speeds: tuple[str, ...]) -> str:
    """Table II analogue: rows = paper and detectors, columns = constraint x speed."""
    head = ["detector"] + [f"{CONSTRAINT_TITLES[q]} {s}" for q in CONSTRAINTS for s in speeds]
    lines = _table_head(head)
    lines.append("| paper (Table II) | " + " | ".join(
        f"{PAPER_TABLE_II[q][s]:.1f}" for q in CONSTRAINTS for s in speeds) + " |")
    for det in tab["detector"].unique():
        cells = []
        for q in CONSTRAINTS:
            for s in speeds:
                r = tab[(tab.detector == det) & (tab.constraint == q) & (tab.speed == s)]
                cells.append(_cell(r["mean"].iloc[0], r["se"].iloc[0]) if len(r) else "—")
        lines.append(f"| {det} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def participant_markdown(tab: pd.DataFrame) -> str:
    parts = list(dict.fromkeys(tab["participant"]))
    head = ["detector", "constraint", *parts]
    lines = _table_head(head)
    for det in tab["detector"].unique():
        for q in CONSTRAINTS:
            cells = []
            for p in parts:
                r = tab[(tab.detector == det) & (tab.constraint == q) & (tab.participant == p)]
                cells.append(_cell(r["mean"].iloc[0], r["se"].iloc[0]) if len(r) else "—")
            lines.append(f"| {det} | {CONSTRAINT_TITLES[q]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def metrics_markdown(met: pd.DataFrame) -> str:
    head = ["detector", "constraint", "scored frames", "unsafe share", "sensitivity",
            "specificity", "balanced accuracy", "false alarms / h (clean)"]
    lines = _table_head(head)
    for r in met.itertuples():
        lines.append(f"| {r.detector} | {CONSTRAINT_TITLES[r.constraint]} | {r.frames} | "
                     f"{_num(r.unsafe_share, '{:.4f}')} | {_num(r.sensitivity)} | "
                     f"{_num(r.specificity)} | {_num(r.balanced_accuracy)} | "
                     f"{_num(r.false_alarms_per_hour, '{:.1f}')} |")
    return "\n".join(lines)


def events_markdown(ev: pd.DataFrame) -> str:
    head = ["detector", "stumble kind", "events", "detected", "detection rate",
            "median latency (s)", "same window in the twin"]
    lines = _table_head(head)
    for r in ev.itertuples():
        lines.append(f"| {r.detector} | {r.kind} | {r.events} | {r.detected} | "
                     f"{_num(r.rate, '{:.2f}')} | {_num(r.median_latency_s, '{:.2f}')} | "
                     f"{_num(r.twin_rate, '{:.2f}')} |")
    return "\n".join(lines)


def headline_markdown(pooled: dict[str, dict[str, PooledScore]], budget: float) -> str:
    """Event detection at the false-alarm budget, AUC and the operating point, per detector and
    constraint."""
    head = ["detector", "constraint", "frame AUC", f"events detected at {budget:g} FA/h",
            "twin (chance) there", f"area to {budget:g} FA/h", "threshold", "FA/h",
            "events detected", "twin (chance)", "sensitivity", "specificity"]
    lines = _table_head(head)
    for det, per_q in pooled.items():
        for q, p in per_q.items():
            m = p.metrics
            lines.append(
                f"| {det} | {CONSTRAINT_TITLES[q]} | {_num(m['auc'])} | "
                f"{_num(m['detection_at_budget'], '{:.2f}')} | "
                f"{_num(m['chance_at_budget'], '{:.2f}')} | "
                f"{_num(m['area_to_budget'], '{:.2f}')} | {_num(m['threshold'], '{:.4g}')} | "
                f"{_num(m['fa_per_hour'], '{:.1f}')} | "
                f"{_num(m['event_detection_rate'], '{:.2f}')} | "
                f"{_num(m['event_chance_rate'], '{:.2f}')} | {_num(m['sensitivity'])} | "
                f"{_num(m['specificity'])} |")
    return "\n".join(lines)


def calibration_check_markdown(pooled: dict[str, dict[str, PooledScore]],
                               budget: FalseAlarmBudget) -> str:
    """Per calibrated detector and constraint: false alarms per hour on these (evaluation)
    clean trials at the calibrated thresholds, and their ratio to the budget."""
    head = ["detector", "constraint", "FA/h (flag)", f"÷ {budget.medium_per_hour:g}",
            "FA/h (PSM low)", f"÷ {budget.low_per_hour:g}"]
    lines = _table_head(head)
    for det, per_q in pooled.items():
        if not det.endswith(CALIBRATED_SUFFIX):
            continue
        for q, p in per_q.items():
            m = p.metrics
            fa, low = m["fa_per_hour"], m["fa_per_hour_low"]
            lines.append(
                f"| {det} | {CONSTRAINT_TITLES[q]} | {_num(fa, '{:.1f}')} | "
                f"{_num(None if fa is None else fa / budget.medium_per_hour, '{:.2f}')} | "
                f"{_num(low, '{:.1f}')} | "
                f"{_num(None if low is None else low / budget.low_per_hour, '{:.2f}')} |")
    return "\n".join(lines)


def render_table(config: BenchmarkConfig, df: pd.DataFrame, result: BenchResult,
                 map_provenance: str, pooled: dict[str, dict[str, PooledScore]] | None = None,
                 budget: FalseAlarmBudget | None = None, calibration: dict | None = None
                 ) -> str:
    """The whole ``table.md``."""
    budget = budget or FalseAlarmBudget()
    pooled = pooled if pooled is not None else threshold_free(result, budget)
    speeds = tuple(s for s in SPEEDS if s in config.speeds)
    n_trials = df[["participant", "speed", "trial", "perturb"]].drop_duplicates().shape[0]
    all_tab = success_table(df, "speed")
    pert_tab = success_table(df[df["perturb"]], "speed")
    part_tab = success_table(df[df["detector"] == PSM_DETECTOR].assign(
        detector=PSM_DETECTOR), "participant")
    part_base = success_table(df[df["detector"] == "always_safe"], "participant")
    met = pooled_metrics(df)
    ev = event_table(result.scores, result.twin_events)
    psm_se = all_tab[all_tab.detector == PSM_DETECTOR]["se"]
    return "\n".join([
        "# Benchmark: the PSM beside baselines, threshold-free and at Table II's operating point",
        "",
        f"Trials: participants {', '.join(config.participants)}; speeds {', '.join(speeds)}; "
        f"{config.trials} trial(s) per participant and speed, each run without and with "
        f"stumbles: {n_trials} trials scored. Base seed {config.seed} (evaluation namespace). "
        f"Sensor preset `{config.sensor}`. Every detector is scored on the same frames "
        f"(after the PSM's error window fills; `scenarios.evaluation`).",
        "",
        f"Calibration: {calibration_note(calibration)}",
        "",
        f"Probability map: {map_provenance}",
        "",
        f"## Headline: stumbles detected at {budget.medium_per_hour:g} false alarms per hour",
        "",
        headline_markdown(pooled, budget.medium_per_hour),
        "",
        "Per constraint, from each detector's continuous score (the PSM: E_θ, E_ω; baselines: "
        "their own statistic, the same for both constraints). *Frame AUC*: the probability "
        "that a scored frame labelled unsafe by the twin method scores above one labelled "
        "safe (0.5 = chance). *Events detected at the budget*: as the threshold moves, the "
        "share of stumbles whose window (onset to end + "
        f"{EVENT_GRACE_S:g} s) holds a score above it, at the lowest threshold whose false "
        "alarms on the clean trials stay within the budget (an oracle reading of the curve on "
        "the scored trials: the best any threshold could do); *twin (chance)*: the share of "
        "the same windows of the unperturbed twins above that threshold; *area*: the "
        "detection curve's mean over 0 to the budget (1 = every stumble at no false alarm). "
        "The last columns are the detector's own operating point (threshold: Table I's "
        "ε_e,m, a published one, or a calibrated one): false-alarm episodes (flags closer "
        "than 1 s merged) per hour of the clean trials, the share of stumbles detected by "
        "this constraint's flag, and frame sensitivity and specificity. "
        "`metrics.json` holds these numbers; `roc.png` and `events_vs_false_alarms.png` the "
        "curves. Definitions: docs/benchmark.md.",
        "",
        *([f"### Calibrated thresholds on these trials (budget {budget.medium_per_hour:g} / h "
           f"for the flag, {budget.low_per_hour:g} / h for the PSM's low level)", "",
           calibration_check_markdown(pooled, budget), "",
           "False alarms per hour of the clean evaluation trials at the thresholds calibrated "
           "on the calibration trials, and their ratio to the budget (1 = as calibrated; "
           "the difference is the calibration's sampling error and the Poisson noise of few "
           "episodes).", ""] if calibration is not None else []),
        "## (a, c) Mean success % per speed, all trials (± standard error over trials)",
        "",
        table2_markdown(all_tab, speeds),
        "",
        f"Largest standard error of the PSM's cells: {np.nanmax(psm_se):.2f} points."
        if psm_se.notna().any() else "Standard errors need at least two trials per cell.",
        "",
        "A frame counts as correct when the detector's flag equals the twin label "
        "(docs/benchmark.md); `always_safe` never flags, so its success % is the share of "
        "safe frames.",
        "",
        "### Perturbed trials only",
        "",
        table2_markdown(pert_tab, speeds),
        "",
        "## (b) Success % per participant (all speeds and trials)",
        "",
        participant_markdown(pd.concat([part_tab, part_base], ignore_index=True)),
        "",
        "## (d) Frame metrics pooled over all scored frames",
        "",
        metrics_markdown(met),
        "",
        "False alarms per hour: flagged episodes of either constraint (closer than 1 s merged) "
        "per scored hour of the unperturbed trials, where no frame is unsafe (the headline "
        "counts each constraint's own). Baselines flag both constraints alike.",
        "",
        f"## (d) Event detection per stumble kind (flag on either constraint between onset and "
        f"end + {EVENT_GRACE_S:g} s)",
        "",
        events_markdown(ev),
        "",
        "\"Same window in the twin\": the share of these windows in which the detector also "
        "flags on the unperturbed run of the same trial (identical before the stumble): the "
        "rate a detector reaches by flagging often, without seeing the stumble. A detection "
        "rate means something only above it.",
        "",
    ])


def _floor(values: pd.Series) -> float:
    """Lower y limit of a success % axis: 10 % steps below the smallest value, at least 0."""
    lo = float(np.nanmin(values.to_numpy(dtype=float))) if len(values) else 0.0
    return max(0.0, 10.0 * math.floor((lo - 2.0) / 10.0))


def _figures(config: BenchmarkConfig, df: pd.DataFrame, result: BenchResult
             ) -> dict[str, bytes]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = [s for s in SPEEDS if s in config.speeds]
    detectors = list(dict.fromkeys(df["detector"]))
    tab = success_table(df, "speed")
    figs: dict[str, bytes] = {}

    def png(fig) -> bytes:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        plt.close(fig)
        return buf.getvalue()

    # (a, c) Table II analogue
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True, constrained_layout=True)
    width = 0.8 / len(detectors)
    x = np.arange(len(speeds))
    for ax, q in zip(axes, CONSTRAINTS, strict=True):
        for k, det in enumerate(detectors):
            r = tab[(tab.detector == det) & (tab.constraint == q)].set_index("speed")
            ax.bar(x + (k - (len(detectors) - 1) / 2) * width,
                   [r["mean"].get(s, np.nan) for s in speeds], width,
                   yerr=[np.nan_to_num(r["se"].get(s, np.nan)) for s in speeds],
                   label=det, capsize=2)
        ax.plot(x, [PAPER_TABLE_II[q][s] for s in speeds], "k*", ms=12, label="paper")
        ax.set_xticks(x, speeds)
        ax.set_title(f"success %: {CONSTRAINT_TITLES[q]}")
        ax.set_xlabel("speed")
        ax.set_ylim(_floor(tab["mean"]), 100.5)
    axes[0].set_ylabel("mean success % (± SE; axis not from 0)")
    axes[1].legend(loc="lower right", fontsize=8)
    figs["table2.png"] = png(fig)

    # (b) per participant (PSM, with always_safe as reference)
    parts = list(dict.fromkeys(df["participant"]))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True, constrained_layout=True)
    ptab = success_table(df[df.detector == PSM_DETECTOR], "participant")
    btab = success_table(df[df.detector == "always_safe"], "participant")
    xp = np.arange(len(parts))
    for ax, q in zip(axes, CONSTRAINTS, strict=True):
        r = ptab[ptab.constraint == q].set_index("participant")
        b = btab[btab.constraint == q].set_index("participant")
        ax.bar(xp, [r["mean"][p] for p in parts], 0.6,
               yerr=[np.nan_to_num(r["se"][p]) for p in parts], capsize=3, label="PSM")
        ax.plot(xp, [b["mean"][p] for p in parts], "k_", ms=30, mew=2, label="always_safe")
        ax.set_xticks(xp, parts)
        ax.set_title(f"PSM success per participant: {CONSTRAINT_TITLES[q]}")
        ax.set_ylim(_floor(ptab["mean"]), 100.5)
    axes[0].set_ylabel("mean success % (± SE)")
    axes[1].legend(loc="lower right")
    figs["participants.png"] = png(fig)

    # (d) event detection per kind
    ev = event_table(result.scores, result.twin_events)
    fig, ax = plt.subplots(figsize=(8, 3.8), constrained_layout=True)
    kinds = list(dict.fromkeys(ev["kind"])) if len(ev) else []
    xk = np.arange(len(kinds))
    for k, det in enumerate(detectors):
        r = ev[ev.detector == det].set_index("kind") if len(ev) else ev
        xs = xk + (k - (len(detectors) - 1) / 2) * width
        ax.bar(xs, [r["rate"].get(kind, np.nan) for kind in kinds], width, label=det)
        ax.plot(xs, [r["twin_rate"].get(kind, np.nan) for kind in kinds], "_", ms=10, mew=2,
                color="k", label="same window, twin" if k == 0 else None)
    ax.set_xticks(xk, kinds)
    ax.set_ylim(0, 1)
    ax.set_ylabel("event detection rate")
    ax.set_title("stumbles detected (either constraint)")
    ax.legend(fontsize=8)
    figs["events.png"] = png(fig)
    return figs


def write_outputs(out: Path, config: BenchmarkConfig, result: BenchResult,
                  budget: FalseAlarmBudget | None = None, calibration: dict | None = None
                  ) -> pd.DataFrame:
    """Write results.csv, metrics.json, table.md and the figures into ``out`` (each file
    atomically)."""
    budget = budget or FalseAlarmBudget()
    df = results_frame(result.scores)
    pooled = threshold_free(result, budget)
    pmap = load_default_map()
    provenance = pmap.metadata.get("provenance", "(no provenance recorded)")
    atomic_write_bytes(out / "results.csv", df.to_csv(index=False).encode("utf-8"))
    atomic_write_bytes(out / "metrics.json", json.dumps(
        metrics_document(pooled), indent=2, allow_nan=False).encode("utf-8"))
    atomic_write_bytes(out / "table.md", render_table(
        config, df, result, provenance, pooled, budget, calibration).encode("utf-8"))
    for name, data in _figures(config, df, result).items():
        atomic_write_bytes(out / name, data)
    for name, data in curve_figures(pooled, budget.medium_per_hour).items():
        atomic_write_bytes(out / name, data)
    return df


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m scenarios.benchmark",
        description="Table II analogue: the PSM's success % per constraint and speed beside "
                    "baselines, with sensitivity, specificity, event detection and false alarms.")
    parser.add_argument("--trials", type=int, default=None,
                        help=f"trials per participant and speed, each run clean and perturbed "
                             f"(default {DEFAULT_TRIALS}; --quick: {QUICK_TRIALS})")
    parser.add_argument("--quick", action="store_true",
                        help=f"smoke run: {QUICK_TRIALS} trial per participant and speed")
    parser.add_argument("--out", type=Path, default=Path("benchmark-out"),
                        help="output folder (default benchmark-out)")
    parser.add_argument("--participants", default=",".join(PARTICIPANTS),
                        help="comma-separated participant ids (default all)")
    parser.add_argument("--speeds", default=",".join(SPEEDS),
                        help="comma-separated speeds (default all)")
    parser.add_argument("--seed", type=int, default=EVALUATION_SEED,
                        help=f"base seed, an evaluation seed (default {EVALUATION_SEED})")
    parser.add_argument("--calibration", type=Path, default=None,
                        help="calibration.json from python -m scenarios.calibrate: also score "
                             "each calibrated detector, as '<name> (calibrated)'")
    parser.add_argument("--fa-per-hour", type=float, default=None,
                        help=f"false-alarm budget (episodes per clean hour) at which the "
                             f"detection curves are read (default: the calibration's medium "
                             f"budget, else {FalseAlarmBudget().medium_per_hour:g})")
    add_sensor_option(parser)
    add_executor_options(parser)
    add_common_options(parser, progress=True)
    add_overwrite_option(parser)
    return parser


def load_calibration(path: Path, sensor: str | None) -> dict:
    """A ``calibration.json`` (``scenarios.calibrate``), checked to be one and (unless
    ``sensor`` is None) to match the sensor preset ``sensor``; one-line ``ValueError``
    otherwise."""
    try:
        data = json.loads(Path(path).read_text("utf-8"))
    except FileNotFoundError:
        raise ValueError(f"--calibration: {str(path)!r} does not exist") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"--calibration: {str(path)!r} is not JSON ({exc})") from None
    if not isinstance(data, dict) or data.get("kind") != "psm-testbed calibration":
        raise ValueError(f"--calibration: {str(path)!r} is not a calibration.json of "
                         "python -m scenarios.calibrate")
    if data.get("seed_namespace") != "calibration":
        raise ValueError(f"--calibration: {str(path)!r} was not made on calibration seeds")
    if sensor is not None and data.get("sensor") != sensor:
        raise ValueError(f"--calibration: calibrated on sensor preset {data.get('sensor')!r}, "
                         f"the benchmark records with {sensor!r}")
    return data


def _main(argv: list[str] | None = None) -> int:
    from psm.output_folder import check_output_folder, output_folder

    args = build_parser().parse_args(argv)
    trials = args.trials if args.trials is not None else (
        QUICK_TRIALS if args.quick else DEFAULT_TRIALS)
    start = time.perf_counter()
    check_output_folder(args.out, command=COMMAND, overwrite=args.overwrite)
    try:
        config = BenchmarkConfig(participants=csv_list(args.participants, "--participants"),
                                 speeds=csv_list(args.speeds, "--speeds"), trials=trials,
                                 seed=args.seed, sensor=args.sensor)
        executor = ExecutorConfig(workers=args.workers, scheduler=args.scheduler)
        calibration = (load_calibration(args.calibration, config.sensor)
                       if args.calibration is not None else None)
        budget = FalseAlarmBudget.of_run(args.fa_per_hour, calibration)
        result = run_benchmark(config, executor, progress=not args.no_progress,
                               calibration=calibration)
    except (ValueError, SchedulerUnreachable) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with output_folder(args.out, command=COMMAND, overwrite=args.overwrite) as tmp:
        write_outputs(tmp, config, result, budget, calibration)
    table = (args.out / "table.md").read_text()
    headline = table.split("## Headline")[1].split("\n\nPer constraint")[0]
    section = table.split("## (a, c)")[1].split("### Perturbed")[0]
    print("## Headline" + headline.rstrip() + "\n")
    print("## (a, c)" + section.rstrip())
    print(f"\nwrote {args.out}/table.md, metrics.json, results.csv, table2.png, "
          f"participants.png, events.png, roc.png, events_vs_false_alarms.png "
          f"({time.perf_counter() - start:.0f} s)")
    return 0


def main(argv: list[str] | None = None) -> int:
    from psm.errors import run_command

    return run_command(_main, argv, prog=COMMAND)


if __name__ == "__main__":
    sys.exit(main())
