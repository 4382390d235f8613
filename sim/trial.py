"""One simulated trial: participant + speed + seed (+ stumbles) -> the physics' truth and labels.

This is the one function every command calls to simulate (``scenarios.run``, ``generate``,
``benchmark``, ``build_map``, ``sweep``)::

    trial = simulate_trial(TrialKey(participant="p1", speed="fast", seed=0, trial=0, perturb=True))
    trial.truth            # sim.truth.ImuTruth at the physics rate (200 Hz)
    trial.labels           # sim.labels.TrialLabels at the same rate

Randomness comes only from ``sim.seeding.trial_seed_sequence(seed, participant, speed, trial)``:
the ``"motion"`` stream scripts the motion, the ``"perturb"`` stream draws the stumbles, and the
``"sensor"`` stream (used by ``sim.recording``) the device. Adding a trial or changing the worker
count therefore never changes another trial.

A perturbed trial is simulated twice from the same plan: once with its stumbles and once without
(the *twin*); the labels compare the two (``sim.labels``, docs/datasets.md).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import mujoco
import numpy as np

from sim import names as N
from sim.labels import LabelConfig, TrialLabels, no_labels, twin_labels
from sim.motions import SEGMENTS, MotionConfig, MotionPlan, SegmentSpan, plan_motion
from sim.participants import Participant, get_participant
from sim.perturb import (
    NO_EVENT,
    Perturbation,
    PerturbationConfig,
    PerturbationHook,
    body_mass_kg,
    draw_perturbations,
)
from sim.seeding import stream
from sim.trial_key import TrialKey
from sim.truth import ImuTruth
from sim.world import Disturbance, World, build_model, check_sites, model_hash, settle


@dataclass(frozen=True)
class SimulationConfig:
    """Every setting of the simulation besides the key (one typed config per concern)."""

    motion: MotionConfig = field(default_factory=MotionConfig)
    perturbation: PerturbationConfig = field(default_factory=PerturbationConfig)
    labels: LabelConfig = field(default_factory=LabelConfig)


@dataclass(frozen=True)
class SimulatedTrial:
    """The physics of one trial.

    Attributes:
        key: what was simulated.
        participant: the participant's body and Table I parameters.
        truth: the IMU site's truth at the physics rate (sample ``i`` at ``t = i * dt``).
        twin_truth: the unperturbed twin's truth (``None`` for an unperturbed trial).
        segments: the scripted segments, in order, covering the trial.
        segment_index: (N,) int, index into ``sim.motions.SEGMENTS`` per truth sample.
        perturbations: the injected stumbles (empty when unperturbed).
        event_index: (N,) int, per truth sample the index into ``perturbations`` of the stumble
            acting then, ``-1`` (``sim.perturb.NO_EVENT``) for none.
        labels: the ground-truth labels per truth sample.
        qpos: (intervals + 1, nq) generalised positions every control interval (for rendering).
        control_dt: control interval, s (one 100 Hz IMU sample).
        model_hash: SHA-256 of the participant's compiled MJCF.
        warnings: MuJoCo warnings by name (empty when none), the larger count of the run and its
            twin.
        max_penetration_m: deepest contact penetration per support surface, m (run and twin).
        site_truths: the truth of every IMU site simulated (``sim.world.SENSOR_SITES``) by name,
            the chest's being ``truth``; the labels are always the chest's (the trunk's).
    """

    key: TrialKey
    participant: Participant
    truth: ImuTruth
    twin_truth: ImuTruth | None
    segments: tuple[SegmentSpan, ...]
    segment_index: np.ndarray
    perturbations: tuple[Perturbation, ...]
    event_index: np.ndarray
    labels: TrialLabels
    qpos: np.ndarray
    control_dt: float
    model_hash: str
    warnings: dict[str, int]
    max_penetration_m: dict[str, float]
    site_truths: dict[str, ImuTruth] = field(default_factory=dict)

    def site_truth(self, site: str = "chest") -> ImuTruth:
        """The truth of the IMU ``site`` (``"chest"`` or, if simulated, ``"waist"``)."""
        if site == "chest":
            return self.truth
        if site not in self.site_truths:
            raise ValueError(f"the trial was simulated without the {site} IMU; simulate it "
                             f"with sites=(..., {site!r})")
        return self.site_truths[site]

    @property
    def duration_s(self) -> float:
        return float(self.truth.t[-1])

    def segment_names(self, index: np.ndarray | None = None) -> np.ndarray:
        """Segment name per truth sample (or at the truth samples ``index``)."""
        names = np.array(SEGMENTS, dtype=object)
        seg = self.segment_index if index is None else self.segment_index[index]
        return names[seg]

    def event_names(self, index: np.ndarray | None = None) -> np.ndarray:
        """Stumble kind per truth sample (``"none"`` outside every stumble)."""
        kinds = np.array([p.kind for p in self.perturbations] + ["none"], dtype=object)
        ev = self.event_index if index is None else self.event_index[index]
        return kinds[np.where(ev == NO_EVENT, len(self.perturbations), ev)]


_SETTLED: dict[tuple, mujoco.MjData] = {}
_SETTLED_MAX = 32


def _settled_start(participant: Participant, sites: tuple[str, ...], model: mujoco.MjModel,
                   plan: MotionPlan) -> mujoco.MjData:
    """``sim.world.settle(model, plan)``, computed once per participant, sites and first posture
    in a process: the settled state is a function of the compiled model and the plan's first
    sample only (the lying posture, the same for every seed), whose bytes are the key."""
    key = (participant, sites, plan.pelvis_pos[0].tobytes(), plan.pelvis_quat[0].tobytes(),
           plan.ctrl[0].tobytes(), float(model.opt.timestep))
    data = _SETTLED.get(key)
    if data is None:
        if len(_SETTLED) >= _SETTLED_MAX:
            _SETTLED.pop(next(iter(_SETTLED)))
        data = _SETTLED[key] = settle(model, plan)
    return data


def combine_disturbances(scripted: Disturbance | None, extra: Disturbance | None
                         ) -> Disturbance | None:
    """What acts in one interval: the stumble's disturbance (``scripted``) and ``extra`` (an
    assistive device, the Gymnasium env's action) together. ``None`` where neither acts; either
    alone as it is; both: wrenches, pelvis shifts, rotation vectors and reference offsets added,
    the foot friction ``extra``'s where it gives one."""
    if extra is None:
        return scripted
    if scripted is None:
        return extra
    return Disturbance(
        scripted.wrench_w + extra.wrench_w, scripted.pelvis_shift_w + extra.pelvis_shift_w,
        scripted.pelvis_rotvec_w + extra.pelvis_rotvec_w, scripted.ctrl_offset + extra.ctrl_offset,
        scripted.foot_friction if extra.foot_friction is None else extra.foot_friction)


class TrialRun:
    """One trial as explicit state, stepped one control interval at a time::

        run = TrialRun(key, config)            # plan, stumbles, hook, world at t = 0
        while not run.done:
            run.step(extra)                    # extra: sim.world.Disturbance or None
        trial = run.finish()                   # SimulatedTrial (labels against the twin)

    ``run.run()`` steps to the end with no extra disturbance (what :func:`simulate_trial` does),
    in C wherever nothing acts (``World.advance``).

    The run and its *twin* (the same trial with nothing acting but the script) are one computation
    until the first interval in which something acts (a stumble, ``PerturbationHook``, or an
    ``extra``): there the twin is forked off the run (``World.fork``, the *branch*) and continues
    on its own, in C, as far as it is asked for (``twin_rows``, :meth:`finish`). Before the branch
    the twin's samples are the run's, bit for bit (``tests/test_perturb.py``).

    Args:
        key: the trial.
        config: the simulation settings (motion, stumbles, labels).
        sites: the IMU sites whose truth is kept (``sim.world.SENSOR_SITES``).
    """

    def __init__(self, key: TrialKey, config: SimulationConfig | None = None, *,
                 sites=("chest",)) -> None:
        self.key = key
        self.config = config or SimulationConfig()
        self.participant = get_participant(key.participant)
        self.sites = check_sites(sites)
        seq = key.seed_sequence()
        model = build_model(self.participant, self.sites)
        self.plan: MotionPlan = plan_motion(self.participant, key.speed, stream(seq, "motion"),
                                            dt=model.opt.timestep, config=self.config.motion)
        self.world = World(model, self.plan,
                           start=_settled_start(self.participant, self.sites, model, self.plan))
        self.perturbations: tuple[Perturbation, ...] = ()
        self.hook: PerturbationHook | None = None
        if key.perturb:
            self.perturbations = draw_perturbations(
                self.plan, self.config.perturbation, stream(seq, "perturb"),
                body_mass_kg=body_mass_kg(model))
            self.hook = PerturbationHook(self.perturbations, self.plan, model,
                                         control_dt=self.world.control_dt)
        self._twin: World | None = None
        self.branch: int | None = None
        """The first control interval in which something acted (``None`` before it)."""

    @property
    def done(self) -> bool:
        return self.world.done

    @property
    def interval(self) -> int:
        """Control intervals simulated so far."""
        return self.world.interval

    @property
    def n_intervals(self) -> int:
        return self.world.n_intervals

    @property
    def control_dt(self) -> float:
        return self.world.control_dt

    def step(self, extra: Disturbance | None = None) -> None:
        """Advance one control interval: the stumble's disturbance of this interval (if any)
        together with ``extra`` (:func:`combine_disturbances`)."""
        world = self.world
        scripted = None if self.hook is None else self.hook.disturbance(world)
        disturbance = combine_disturbances(scripted, extra)
        if disturbance is not None:
            self._branch_here()
        world.step(disturbance)

    def run(self) -> None:
        """Step to the end of the script with no extra disturbance: in one call into MuJoCo
        between the intervals in which a stumble acts (``World.advance``), and one per stretch
        of intervals in which it acts (``World.step_block``)."""
        world = self.world
        active = np.zeros(0, dtype=bool) if self.hook is None else self.hook.active
        acting = np.flatnonzero(active)
        quiet = np.flatnonzero(~active)
        while not world.done:
            later = acting[acting >= world.interval]
            quiet_until = int(later[0]) if later.size else world.n_intervals
            if quiet_until > world.interval:
                world.advance(min(quiet_until, world.n_intervals) - world.interval)
                continue
            after = quiet[quiet > world.interval]
            end = min(int(after[0]) if after.size else len(active), world.n_intervals)
            disturbances = [self.hook.disturbance_at(k) for k in range(world.interval, end)]
            self._branch_here()
            world.step_block(disturbances)

    def _branch_here(self) -> None:
        """Something acts from this interval on: fork the twin off here, unless it already
        was."""
        if self.branch is None:
            self.branch = self.world.interval
            self._twin = self.world.fork()

    def twin_world(self) -> World | None:
        """The twin's world, advanced at least to the run's interval (it may be ahead: the twin
        is simulated in blocks; ``None`` before the branch). Its warnings count as far as it
        was simulated."""
        return self._twin_until(self.world.interval)

    def _twin_until(self, interval: int) -> World | None:
        twin = self._twin
        if twin is not None and twin.interval < interval:
            twin.advance(interval - twin.interval)
        return twin

    def twin_rows(self, index: np.ndarray, *, ahead: int = 0
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The twin's truth rows ``index`` (as ``World.truth_rows``), simulated as far as the run
        (and, to save calls, up to ``ahead`` intervals further); the run's own rows before the
        branch."""
        twin = self._twin
        if twin is None:
            return self.world.truth_rows(index)
        need = self.world.interval
        if twin.interval < need:
            self._twin_until(min(need + ahead, twin.n_intervals))
        return twin.truth_rows(index)

    def finish(self) -> SimulatedTrial:
        """The trial as simulated so far (all of it once :attr:`done`), labelled against its twin
        up to the same time: a perturbed trial, or any run in which something acted, has twin
        labels (``sim.labels.twin_labels``); an unperturbed run in which nothing acted has none."""
        world, k = self.world, self._finished_intervals()
        truth = world.truth(intervals=k)
        twin = self.twin_world()
        twin_truth: ImuTruth | None = None
        warnings = world.warnings()
        surfaces = world.penetration_m(k)
        if twin is not None:  # (it may have been simulated ahead of the run)
            twin_truth = twin.truth(intervals=k)
            surfaces = np.maximum(surfaces, twin.penetration_m(k))
            for name, count in twin.warnings().items():
                warnings[name] = max(warnings.get(name, 0), count)
        elif self.key.perturb:
            twin_truth = world.truth(intervals=k)  # nothing acted: the run is its own twin
        labels = (twin_labels(truth, twin_truth, self.perturbations, self.config.labels)
                  if twin_truth is not None else no_labels(len(truth)))
        return self._trial(self.key, world, k, truth, self.perturbations, twin_truth, labels,
                           warnings, surfaces)

    def finish_twin(self) -> SimulatedTrial:
        """The twin as a trial of its own: the unperturbed trial of the same seed key (what
        ``simulate_trial`` of that key gives, bit for bit), as far as the run was simulated."""
        k = self._finished_intervals()
        world = self.twin_world() or self.world
        truth = world.truth(intervals=k)
        return self._trial(dataclasses.replace(self.key, perturb=False), world, k, truth, (),
                           None, no_labels(len(truth)), world.warnings(), world.penetration_m(k))

    def _finished_intervals(self) -> int:
        if self.world.interval < 1:
            raise RuntimeError("TrialRun.finish needs at least one simulated interval")
        return self.world.interval

    def _trial(self, key: TrialKey, world: World, intervals: int, truth: ImuTruth,
               perturbations: tuple[Perturbation, ...], twin_truth: ImuTruth | None,
               labels: TrialLabels, warnings: dict[str, int], surfaces: np.ndarray
               ) -> SimulatedTrial:
        n = len(truth)
        event_index = np.full(n, NO_EVENT, dtype=np.int64)
        for k, p in enumerate(perturbations):
            event_index[(truth.t >= p.onset_s) & (truth.t < p.onset_s + p.duration_s)] = k
        return SimulatedTrial(
            key=key,
            participant=self.participant,
            truth=truth,
            twin_truth=twin_truth,
            segments=self.plan.segments,
            segment_index=np.asarray(self.plan.segment_index(truth.t), dtype=np.int64),
            perturbations=perturbations,
            event_index=event_index,
            labels=labels,
            qpos=world.qpos(intervals=intervals),
            control_dt=world.control_dt,
            model_hash=model_hash(self.participant, self.sites),
            warnings=warnings,
            max_penetration_m={s: float(v) for s, v in zip(N.SUPPORT_SURFACES, surfaces,
                                                             strict=True)},
            site_truths={site: truth if site == "chest" else world.truth(site, intervals=intervals)
                         for site in self.sites},
        )


def simulate_trial(key: TrialKey, config: SimulationConfig | None = None, *,
                   sites=("chest",)) -> SimulatedTrial:
    """Simulate the trial ``key`` (and, if perturbed, its unperturbed twin) and label it:
    ``TrialRun(key, config, sites=sites)``, run to the end (:meth:`TrialRun.run`), finished.

    ``sites`` are the IMU sites whose truth is kept (``sim.world.SENSOR_SITES``); the extra site
    does not change the physics, so the chest's truth and the labels do not depend on it.

    The perturbed run branches off the twin at the first control interval in which a stumble acts
    (``PerturbationHook.first_interval``; ``World.fork``): before that the two runs are the same
    computation, so the branch is bit-identical to a perturbed run from t = 0
    (``tests/test_perturb.py``) and saves its unperturbed part.
    """
    run = TrialRun(key, config, sites=sites)
    run.run()
    return run.finish()


def simulate_pair(key: TrialKey, config: SimulationConfig | None = None, *,
                  sites=("chest",)) -> tuple[SimulatedTrial, SimulatedTrial]:
    """``(simulate_trial(clean key), simulate_trial(perturbed key))`` of ``key``'s seed key from one
    simulation: the perturbed trial's twin *is* the clean trial (same seed key, same plan, nothing
    acting), so it is kept as that trial (:meth:`TrialRun.finish_twin`) instead of being
    simulated again. Both are bit-identical to their ``simulate_trial``."""
    run = TrialRun(dataclasses.replace(key, perturb=True), config, sites=sites)
    run.run()
    perturbed = run.finish()
    return run.finish_twin(), perturbed
