"""Stumbles injected through one hook at control-step boundaries (DESIGN.md section 1).

INTERIM: only ``push`` is implemented; trip, slip, failed_stand and sway follow (issue 2).

``draw_perturbations(plan, config, rng)`` draws each perturbed trial's stumbles (kind, onset,
duration, magnitude) from the trial's ``"perturb"`` stream; ``PerturbationHook`` turns them into
the :class:`sim.world.Disturbance` of each control interval, the one way they act on the body.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from sim.motions import MotionPlan
from sim.world import Disturbance, World

KINDS: tuple[str, ...] = ("push",)
NO_EVENT: int = -1
"""``SimulatedTrial.event_index`` outside every stumble."""


@dataclass(frozen=True)
class Perturbation:
    """One injected stumble.

    Attributes:
        kind: one of ``KINDS``.
        onset_s: start, s from the trial's start.
        duration_s: how long the disturbance acts, s.
        magnitude: its size, in ``unit``.
        unit: unit of ``magnitude`` (e.g. ``"N"``).
        direction: (3,) unit vector (world frame) of the disturbance where it has one.
    """

    kind: str
    onset_s: float
    duration_s: float
    magnitude: float
    unit: str
    direction: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class PerturbationConfig:
    """How stumbles are drawn.

    Attributes:
        kinds: the kinds to draw from (uniformly).
        push_force_n: (low, high) lateral push on the thorax while standing, N.
        push_duration_s: (low, high) push duration, s.
    """

    kinds: tuple[str, ...] = KINDS
    push_force_n: tuple[float, float] = (120.0, 220.0)
    push_duration_s: tuple[float, float] = (0.15, 0.3)

    def __post_init__(self) -> None:
        unknown = sorted(set(self.kinds) - set(KINDS))
        if unknown or not self.kinds:
            raise ValueError(f"PerturbationConfig.kinds must be a non-empty subset of "
                             f"{', '.join(KINDS)}; got {self.kinds!r}")


def draw_perturbations(plan: MotionPlan, config: PerturbationConfig, rng: np.random.Generator
                       ) -> tuple[Perturbation, ...]:
    """One stumble per perturbed trial: kind, onset, duration and magnitude from ``rng``."""
    kind = config.kinds[int(rng.integers(len(config.kinds)))]
    span = plan.span("stand")
    onset = float(rng.uniform(span.start_s + 0.2 * span.duration_s,
                              span.start_s + 0.6 * span.duration_s))
    force = float(rng.uniform(*config.push_force_n))
    duration = float(rng.uniform(*config.push_duration_s))
    heading = float(rng.choice([-1.0, 1.0]))
    q = plan.pelvis_quat[int(round(onset / (plan.t[1] - plan.t[0])))]
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    lateral = heading * mat.reshape(3, 3)[:, 1]
    direction = tuple(float(v) for v in lateral / np.linalg.norm(lateral))
    return (Perturbation(kind, onset, duration, force, "N", direction),)


class PerturbationHook:
    """The disturbance of each control interval for a trial's ``perturbations``."""

    def __init__(self, perturbations: tuple[Perturbation, ...], plan: MotionPlan,
                 model: mujoco.MjModel) -> None:
        self.perturbations = perturbations
        self.plan = plan
        self.nu = model.nu

    def disturbance(self, world: World) -> Disturbance | None:
        t0, t1 = world.time, world.time + world.control_dt
        wrench = np.zeros(6)
        for p in self.perturbations:
            if p.onset_s < t1 and t0 < p.onset_s + p.duration_s:
                wrench[:3] += p.magnitude * np.asarray(p.direction)
        if not wrench.any():
            return None
        zero = Disturbance.zero(self.nu)
        return Disturbance(wrench, zero.pelvis_shift_w, zero.pelvis_rotvec_w, zero.ctrl_offset)
