"""Stumbles (sim.perturb): each kind departs clearly from its unperturbed twin, from its onset,
without breaking the physics; draws are deterministic and inside their segments."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from sim import names as N
from sim.motions import MotionPlan, plan_motion
from sim.participants import get_participant
from sim.perturb import (
    KIND_SEGMENTS,
    KIND_UNITS,
    KINDS,
    PerturbationConfig,
    PerturbationHook,
    body_mass_kg,
    disturbance_arrays,
    draw_perturbations,
    episode,
    fall_peak_rate,
    fall_profile,
    push_lean,
)
from sim.seeding import stream
from sim.trial import SimulationConfig, TrialKey, simulate_trial
from sim.world import CONTROL_DT_S, World, build_model

G = 9.81
PENETRATION_TOLERANCE_M = {"floor": 0.01, "mattress": 0.02, "bed_frame": 0.01,
                           "toilet_seat": 0.01, "toilet_bowl": 0.01}  # as tests/test_world.py
# The weakest stumble of each kind: every magnitude range collapsed to its gentle end.
WEAKEST = {
    "trip": {"trip_flexion_deg": "low", "trip_loading_s": "low"},
    "slip": {"slip_extension_deg": "low", "slip_rate_deg_s": "low", "slip_distance_m": "low",
             "slip_drop_m": "low"},
    "push": {"push_body_weight": "low", "push_duration_s": "low", "push_step_s": "low"},
    "failed_stand": {"failed_stand_fall_deg": "low", "failed_stand_fall_s": "high"},
    "sway": {"sway_amplitude_deg": "low", "sway_frequency_hz": "low", "sway_duration_s": "low"},
}
# Participants and speeds the kinds are tried with (a spread, kept short: fast trials).
CASES = {"trip": ("p1", "fast"), "slip": ("p2", "fast"), "push": ("p3", "fast"),
         "failed_stand": ("p4", "fast"), "sway": ("p5", "fast")}


def _plan(participant, speed: str, key: TrialKey, model) -> MotionPlan:
    """The trial ``key``'s motion plan, as ``simulate_trial`` makes it."""
    return plan_motion(participant, speed, stream(key.seed_sequence(), "motion"),
                       dt=model.opt.timestep)


def weakest_config(kind: str) -> PerturbationConfig:
    base = PerturbationConfig()
    pick = {name: (getattr(base, name)[0 if end == "low" else 1],) * 2
            for name, end in WEAKEST[kind].items()}
    return replace(base, kinds=(kind,), **pick)


def _run(kind: str, config: PerturbationConfig, seed: int = 0):
    pid, speed = CASES[kind]
    return simulate_trial(TrialKey(pid, speed, seed=seed, trial=0, perturb=True),
                          SimulationConfig(perturbation=config))


@pytest.fixture(scope="module")
def drawn():
    """One trial of each kind with the default ranges."""
    return {k: _run(k, PerturbationConfig(kinds=(k,))) for k in KINDS}


@pytest.fixture(scope="module")
def weakest():
    """One trial of each kind at its weakest."""
    return {k: _run(k, weakest_config(k), seed=1) for k in KINDS}


def _window(trial):
    p = trial.perturbations[0]
    t = trial.truth.t
    return p, (t >= p.onset_s) & (t < p.onset_s + p.duration_s)


def _check_departure(trial, min_rate_departure: float, min_rate_excess: float) -> None:
    p, win = _window(trial)
    t = trial.truth.t
    labels = trial.labels
    assert labels.unsafe.any(), p
    first = int(np.flatnonzero(labels.unsafe)[0])
    assert first == int(np.searchsorted(t, p.onset_s))  # the label starts at the onset
    # Angular velocity at the same moment, perturbed vs twin.
    rate = np.linalg.norm(trial.truth.gyr, axis=1)
    twin_rate = np.linalg.norm(trial.twin_truth.gyr, axis=1)
    assert labels.velocity_departure_rad_s[win].max() > min_rate_departure
    assert (rate - twin_rate)[win].max() > min_rate_excess
    # Before the onset the two runs are one computation.
    before = t < p.onset_s
    np.testing.assert_array_equal(trial.truth.gyr[before], trial.twin_truth.gyr[before])


def _check_physics(trial) -> None:
    assert trial.warnings == {}
    for name in ("quat_ws", "gyr", "acc", "pos_w"):
        assert np.all(np.isfinite(getattr(trial.truth, name)))
    for surface, depth in trial.max_penetration_m.items():
        assert depth <= PENETRATION_TOLERANCE_M[surface], (surface, depth)


@pytest.mark.parametrize("kind", KINDS)
def test_drawn_stumble_departs_from_its_twin_at_the_onset(drawn, kind):
    """Default draws: the velocity label fires (> 1 rad/s from the twin) and the trunk turns at
    least 0.5 rad/s faster than the twin at the same moment."""
    trial = drawn[kind]
    assert trial.perturbations[0].kind == kind
    _check_departure(trial, min_rate_departure=1.0, min_rate_excess=0.5)
    _check_physics(trial)


@pytest.mark.parametrize("kind", KINDS)
def test_weakest_stumble_still_departs(weakest, kind):
    """At the gentle end of every range a stumble is still labelled from its onset; all but the
    slow sway also pass the 1 rad/s rate threshold (the sway's departure is in orientation)."""
    trial = weakest[kind]
    labels = trial.labels
    if kind == "sway":
        assert labels.unsafe_orientation.any()
        _check_departure(trial, min_rate_departure=0.6, min_rate_excess=0.4)
    else:
        assert labels.unsafe_velocity.any()
        _check_departure(trial, min_rate_departure=1.0, min_rate_excess=0.5)
    _check_physics(trial)


@pytest.mark.parametrize("kind", KINDS)
def test_draws_sit_in_their_segment_and_ranges(kind):
    participant = get_participant("p1")
    model = build_model(participant)
    config = PerturbationConfig(kinds=(kind,))
    for trial in range(4):
        key = TrialKey("p1", "medium", seed=3, trial=trial)
        plan = _plan(participant, "medium", key, model)
        (p,) = draw_perturbations(plan, config, stream(key.seed_sequence(), "perturb"),
                                  body_mass_kg=body_mass_kg(model))
        seg = plan.segments[int(plan.segment_index(np.array([p.onset_s]))[0])].name
        assert seg in KIND_SEGMENTS[kind] and p.segment == seg
        assert p.unit == KIND_UNITS[kind] and p.duration_s > 0
        assert p.onset_s + p.duration_s < plan.duration_s
        low, high = {"trip": config.trip_flexion_deg, "slip": config.slip_extension_deg,
                     "failed_stand": config.failed_stand_fall_deg,
                     "sway": config.sway_amplitude_deg,
                     "push": tuple(f * body_mass_kg(model) * G
                                   for f in config.push_body_weight)}[kind]
        assert low <= p.magnitude <= high
        assert np.linalg.norm(p.direction) == pytest.approx(1.0)
        d = p.to_dict()
        assert d["kind"] == kind and isinstance(d["params"], dict)
        if kind == "failed_stand":  # the planned fall never exceeds the configured peak rate
            i = round(p.onset_s / model.opt.timestep)
            lumbar = plan.ctrl[i, N.ACTUATED_JOINTS.index(N.LUMBAR_FLEXION)]
            travel = plan.pelvis_pitch[i] + lumbar + np.radians(p.magnitude)
            assert fall_peak_rate(travel, p.param("fall_s"), p.param("time_constant_s")) <= (
                config.max_fall_rate_rad_s)


def test_draws_are_deterministic_and_seed_dependent():
    participant = get_participant("p2")
    model = build_model(participant)
    key = TrialKey("p2", "slow", seed=9)
    plan = _plan(participant, "slow", key, model)
    mass = body_mass_kg(model)

    def draw(seed):
        return draw_perturbations(plan, PerturbationConfig(), np.random.default_rng(seed),
                                  body_mass_kg=mass)

    assert draw(1) == draw(1)
    assert len({draw(s) for s in range(8)}) == 8


def test_every_disturbance_is_exactly_zero_outside_its_episode():
    """Exactly 0, not merely small, before the onset and from the end of the episode on, so the
    hook is inactive there (the world then runs the script alone, in one ``mujoco.rollout``)."""
    participant = get_participant("p1")
    model = build_model(participant)
    key = TrialKey("p1", "medium", seed=4)
    plan = _plan(participant, "medium", key, model)
    mass = body_mass_kg(model)
    for kind in KINDS:
        (p,) = draw_perturbations(plan, PerturbationConfig(kinds=(kind,)),
                                  np.random.default_rng(0), body_mass_kg=mass)
        end = p.onset_s + p.duration_s
        t = np.concatenate([[p.onset_s - 0.05], np.linspace(end + 1e-6, plan.duration_s, 50)])
        force, shift, rotvec, offset = disturbance_arrays((p,), plan, mass, t)
        for arr in (force, shift, rotvec, offset):
            assert np.count_nonzero(arr) == 0, kind
        hook = PerturbationHook((p,), plan, model)
        acting = np.flatnonzero(hook.active) * hook.control_dt
        assert acting.size and acting[0] >= p.onset_s - hook.control_dt and acting[-1] < end, kind
        inside = np.array([p.onset_s + 0.3 * p.duration_s])
        _, shift, rotvec, offset = disturbance_arrays((p,), plan, mass, inside)
        assert np.abs(offset).max() > 0.01 or np.abs(rotvec).max() > 0.01, kind


def test_failed_stand_lands_on_the_thighs_and_the_thorax_stays_clear_of_the_mattress(drawn):
    """docs/scenario.md: the thighs take the contacts on the mattress, the thorax stays well
    above it (17-21 cm at the lowest over 30 trials) during the episode."""
    import mujoco

    trial = drawn["failed_stand"]
    p = trial.perturbations[0]
    model = build_model(get_participant(CASES["failed_stand"][0]))
    data = mujoco.MjData(model)
    mattress = model.geom(N.MATTRESS).id
    geoms = {g: model.geom(g).id for g in ("thorax", "left_thigh", "right_thigh")}
    lowest = dict.fromkeys(geoms, np.inf)
    k0, k1 = int(p.onset_s / CONTROL_DT_S), int((p.onset_s + p.duration_s) / CONTROL_DT_S)
    for qpos in trial.qpos[k0:k1 + 1]:
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        for g, gid in geoms.items():
            lowest[g] = min(lowest[g], mujoco.mj_geomDistance(model, data, gid, mattress, 1.0,
                                                              None))
    assert lowest["left_thigh"] < 0 and lowest["right_thigh"] < 0, lowest
    assert lowest["thorax"] > 0.10, lowest


def test_branched_perturbed_run_equals_a_run_from_the_start():
    """simulate_trial branches the perturbed run off the twin; stepping the perturbed world from
    t = 0 gives the same bits."""
    key = TrialKey("p3", "fast", seed=2, trial=0, perturb=True)
    config = SimulationConfig(perturbation=PerturbationConfig(kinds=("slip",)))
    trial = simulate_trial(key, config)
    participant = get_participant("p3")
    model = build_model(participant)
    plan = _plan(participant, "fast", key, model)
    hook = PerturbationHook(trial.perturbations, plan, model)
    world = World(model, plan)
    while not world.done:
        world.step(hook.disturbance(world))
    np.testing.assert_array_equal(world.truth().gyr, trial.truth.gyr)
    np.testing.assert_array_equal(world.truth().acc, trial.truth.acc)


def test_profiles():
    u = np.linspace(0, 1, 101)
    f = fall_profile(u, 0.75)
    assert f[0] == 0.0 and f[-1] == pytest.approx(1.0)
    assert np.all(np.diff(f) > 0) and np.all(np.diff(f, 2) > -1e-12)  # accelerates throughout
    for tc in (0.3, 3.0):  # the closed-form peak rate is the profile's end slope
        u = np.array([1.0 - 1e-6, 1.0])
        slope = np.diff(fall_profile(u, 0.75, tc))[0] / (1e-6 * 0.75)
        assert fall_peak_rate(1.0, 0.75, tc) == pytest.approx(slope, rel=1e-4)
    tau = np.linspace(-0.5, 3.0, 701)
    w = episode(tau, 0.4, 0.2, 1.0)
    assert w[tau < 0].max() == 0 and w[tau > 1.6].max() == 0
    assert w.max() == pytest.approx(1.0)


def test_push_lean_is_an_inverted_pendulum():
    """Just after a short push the lean rate equals the angular impulse over the inertia,
    F T h_p / (M h^2); with no push nothing moves; the balance response brings it back."""
    m, h, hp, force, push = 60.0, 0.95, 1.25, 200.0, 0.02
    tau = np.array([push])
    dt = 1e-3
    lean = push_lean(np.array([push, push + dt]), force_n=force, push_s=push, reaction_s=1.0,
                     mass_kg=m, com_height_m=h, push_height_m=hp, end_s=3.0)
    rate = (lean[1] - lean[0]) / dt
    assert rate == pytest.approx(force * push * hp / (m * h * h), rel=0.05)
    still = push_lean(np.linspace(0, 2, 50), force_n=0.0, push_s=0.2, reaction_s=0.3, mass_kg=m,
                      com_height_m=h, push_height_m=hp, end_s=2.0)
    assert np.abs(still).max() == 0.0
    tau = np.linspace(0, 2.0, 400)
    back = push_lean(tau, force_n=300.0, push_s=0.2, reaction_s=0.35, mass_kg=m,
                     com_height_m=h, push_height_m=hp, end_s=2.0)
    assert back.max() > np.radians(10) and abs(back[-1]) < 1e-9


@pytest.mark.parametrize(("field", "value"), [("kinds", ("stumble",)), ("kinds", ()),
                                              ("trip_flexion_deg", (30.0, 20.0)),
                                              ("push_body_weight", (-0.1, 0.3))])
def test_config_rejects_bad_values_naming_the_option(field, value):
    with pytest.raises(ValueError, match=field) as err:
        PerturbationConfig(**{field: value})
    assert "\n" not in str(err.value)


def test_draw_needs_a_body_mass():
    participant = get_participant("p1")
    model = build_model(participant)
    plan = plan_motion(participant, "fast", np.random.default_rng(0), dt=model.opt.timestep)
    with pytest.raises(ValueError, match="body_mass_kg"):
        draw_perturbations(plan, PerturbationConfig(), np.random.default_rng(0),
                           body_mass_kg=0.0)


def test_slip_foot_slides_on_its_slippery_spot_and_the_model_is_restored():
    """The slipping foot's friction drops while it slides: it moves forward by at least half the
    drawn slide more than in the twin; the model's friction is its own again afterwards."""
    participant = get_participant("p1")
    model = build_model(participant)
    key = TrialKey("p1", "medium", seed=0)
    plan = _plan(participant, "medium", key, model)
    feet = [model.geom(g).id for g in N.FOOT_GEOMS]
    base = model.geom_friction[feet].copy()
    (p,) = draw_perturbations(plan, PerturbationConfig(kinds=("slip",)),
                              np.random.default_rng(3), body_mass_kg=body_mass_kg(model))
    hook = PerturbationHook((p,), plan, model)
    foot = model.body(N.FOOT_GEOMS[int(p.param("stance_side"))]).id  # body named as its geom
    k0 = round(p.onset_s / CONTROL_DT_S)
    k1 = k0 + round((p.param("rise_s") + p.param("hold_s")) / CONTROL_DT_S)

    def slide(with_hook: bool) -> float:
        world = World(model, plan)
        at = {}
        while not world.done:
            if world.interval in (k0, k1):
                at[world.interval] = world.data.xpos[foot].copy()
            if world.interval == k0 + 1 and with_hook:
                assert model.geom_friction[feet[int(p.param("stance_side"))], 0] == p.param(
                    "friction")
            world.step(hook.disturbance(world) if with_hook else None)
        return float(np.dot(at[k1] - at[k0], p.direction))

    extra = slide(True) - slide(False)
    assert extra > 0.5 * p.param("distance_m")
    np.testing.assert_array_equal(model.geom_friction[feet], base)
