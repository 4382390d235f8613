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
from dataclasses import asdict, dataclass, field

import numpy as np

from psm.errors import OptionError
from sim import names as N
from sim.labels import LabelConfig, TrialLabels, no_labels, twin_labels
from sim.motions import SEGMENTS, SPEEDS, MotionConfig, MotionPlan, SegmentSpan, plan_motion
from sim.participants import PARTICIPANTS, Participant, get_participant
from sim.perturb import (
    NO_EVENT,
    Perturbation,
    PerturbationConfig,
    PerturbationHook,
    body_mass_kg,
    draw_perturbations,
)
from sim.seeding import stream, trial_seed_sequence
from sim.truth import ImuTruth
from sim.world import World, WorldCheckpoint, build_model, check_sites, model_hash


@dataclass(frozen=True)
class TrialKey:
    """What identifies a trial. Validated on construction, with one-line errors.

    Attributes:
        participant: participant id (``sim.participants.PARTICIPANTS``).
        speed: ``slow``, ``medium`` or ``fast``.
        seed: base seed (>= 0) of the run or dataset.
        trial: repetition index (>= 0) within (participant, speed).
        perturb: inject stumbles (drawn from the seed) or not.
    """

    participant: str = "p1"
    speed: str = "medium"
    seed: int = 0
    trial: int = 0
    perturb: bool = False

    def __post_init__(self) -> None:
        if self.participant not in PARTICIPANTS:
            raise OptionError(f"participant must be one of {', '.join(PARTICIPANTS)}; "
                              f"got {self.participant!r}")
        if self.speed not in SPEEDS:
            raise OptionError(f"speed must be one of {', '.join(SPEEDS)}; got {self.speed!r}")
        for name in ("seed", "trial"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise OptionError(f"{name} must be a non-negative integer; got {value!r}")

    def seed_sequence(self) -> np.random.SeedSequence:
        return trial_seed_sequence(self.seed, participant=self.participant, speed=self.speed,
                                   trial=self.trial)

    def name(self) -> str:
        """File-name stem, e.g. ``p1-fast-s0-t003-perturbed``."""
        kind = "perturbed" if self.perturb else "clean"
        return f"{self.participant}-{self.speed}-s{self.seed}-t{self.trial:03d}-{kind}"

    def to_dict(self) -> dict:
        return asdict(self)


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


def _run_world(world: World, hook: PerturbationHook | None, *,
               checkpoint_at: int | None = None) -> WorldCheckpoint | None:
    """Run ``world`` from its current interval to the end; return its checkpoint taken at the
    start of interval ``checkpoint_at`` (if given)."""
    checkpoint = None
    while not world.done:
        if world.interval == checkpoint_at:
            checkpoint = world.checkpoint()
        world.step(None if hook is None else hook.disturbance(world))
    return checkpoint


def simulate_trial(key: TrialKey, config: SimulationConfig | None = None, *,
                   sites=("chest",)) -> SimulatedTrial:
    """Simulate the trial ``key`` (and, if perturbed, its unperturbed twin) and label it.

    ``sites`` are the IMU sites whose truth is kept (``sim.world.SENSOR_SITES``); the extra site
    does not change the physics, so the chest's truth and the labels do not depend on it.

    The perturbed run branches off the twin at the first control interval in which a stumble acts
    (``PerturbationHook.first_interval``; ``World.checkpoint`` / ``restore``): before that the two
    runs are the same computation, so the branch is bit-identical to a perturbed run from t = 0
    (``tests/test_perturb.py``) and saves its unperturbed part.
    """
    return _simulate(key, config or SimulationConfig(), check_sites(sites), keep_twin=False)[0]


def simulate_pair(key: TrialKey, config: SimulationConfig | None = None, *,
                  sites=("chest",)) -> tuple[SimulatedTrial, SimulatedTrial]:
    """``(simulate_trial(clean key), simulate_trial(perturbed key))`` of ``key``'s seed key, from
    one simulation of the unperturbed motion: the perturbed trial's twin *is* the clean trial
    (same seed key, same plan, no disturbance), so it is kept as that trial instead of being
    simulated a second time. Both are bit-identical to their :func:`simulate_trial`
    (``tests/test_throughput.py``)."""
    clean, perturbed = dataclasses.replace(key, perturb=False), dataclasses.replace(key,
                                                                                    perturb=True)
    trial, twin = _simulate(perturbed, config or SimulationConfig(), check_sites(sites),
                            keep_twin=True, twin_key=clean)
    return twin, trial


def _simulate(key: TrialKey, cfg: SimulationConfig, sites: tuple[str, ...], *, keep_twin: bool,
              twin_key: TrialKey | None = None) -> tuple[SimulatedTrial, SimulatedTrial | None]:
    """The trial ``key`` and, with ``keep_twin`` (``key`` perturbed), its twin as the trial
    ``twin_key`` (the unperturbed key)."""
    participant = get_participant(key.participant)
    seq = key.seed_sequence()
    model = build_model(participant, sites)
    plan: MotionPlan = plan_motion(participant, key.speed, stream(seq, "motion"),
                                   dt=model.opt.timestep, config=cfg.motion)
    world = World(model, plan)
    perturbations: tuple[Perturbation, ...] = ()
    twin_truth = None
    twin_warnings: dict[str, int] = {}
    twin_penetration = np.zeros(len(N.SUPPORT_SURFACES))
    twin_trial = None
    world.reset()
    if key.perturb:
        perturbations = draw_perturbations(plan, cfg.perturbation, stream(seq, "perturb"),
                                           body_mass_kg=body_mass_kg(model))
        hook = PerturbationHook(perturbations, plan, model, control_dt=world.control_dt)
        branch = _run_world(world, None, checkpoint_at=hook.first_interval())
        twin_truth = world.truth()
        twin_warnings, twin_penetration = world.warnings(), world.max_penetration_m.copy()
        if keep_twin:
            twin_trial = _assemble(twin_key, participant, plan, world, sites, (), None,
                                   {}, np.zeros(len(N.SUPPORT_SURFACES)), cfg)
        if branch is not None:
            world.restore(branch)
            _run_world(world, hook)
    else:
        _run_world(world, None)
    return _assemble(key, participant, plan, world, sites, perturbations, twin_truth,
                     twin_warnings, twin_penetration, cfg), twin_trial


def _assemble(key: TrialKey, participant: Participant, plan: MotionPlan, world: World,
              sites: tuple[str, ...], perturbations: tuple[Perturbation, ...],
              twin_truth: ImuTruth | None, twin_warnings: dict[str, int],
              twin_penetration: np.ndarray, cfg: SimulationConfig) -> SimulatedTrial:
    """The :class:`SimulatedTrial` of ``world`` as simulated so far."""
    truth = world.truth()
    n = len(truth)
    segment_index = plan.segment_index(truth.t)
    event_index = np.full(n, NO_EVENT, dtype=np.int64)
    for k, p in enumerate(perturbations):
        event_index[(truth.t >= p.onset_s) & (truth.t < p.onset_s + p.duration_s)] = k
    labels = (twin_labels(truth, twin_truth, perturbations, cfg.labels)
              if twin_truth is not None else no_labels(n))
    surfaces = np.maximum(world.max_penetration_m, twin_penetration)
    warnings = dict(twin_warnings)
    for name, count in world.warnings().items():
        warnings[name] = max(warnings.get(name, 0), count)
    return SimulatedTrial(
        key=key,
        participant=participant,
        truth=truth,
        twin_truth=twin_truth,
        segments=plan.segments,
        segment_index=np.asarray(segment_index, dtype=np.int64),
        perturbations=perturbations,
        event_index=event_index,
        labels=labels,
        qpos=world.qpos(),
        control_dt=world.control_dt,
        model_hash=model_hash(participant, sites),
        warnings=warnings,
        max_penetration_m={s: float(v) for s, v in zip(N.SUPPORT_SURFACES, surfaces,
                                                         strict=True)},
        site_truths={site: truth if site == "chest" else world.truth(site) for site in sites},
    )
