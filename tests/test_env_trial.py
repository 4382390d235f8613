"""The Gymnasium env runs the trial code of ``sim.trial`` (``TrialRun``): an episode with zero
actions *is* ``simulate_trial`` of its key and simulation config, bit for bit (truth, twin, labels,
contacts), including a non-default motion config; an assisted episode departs from its twin."""

from __future__ import annotations

import numpy as np
import pytest

from sim.env import BedroomToWashroomEnv
from sim.motions import MotionConfig
from sim.trial import SimulationConfig, simulate_trial

TRUTH_FIELDS = ("t", "quat_ws", "gyr", "acc", "pos_w")
LABEL_FIELDS = ("unsafe_orientation", "unsafe_velocity", "orientation_departure_rad",
                "velocity_departure_rad_s")


def episode(env: BedroomToWashroomEnv, seed: int, action: np.ndarray | None = None) -> list[dict]:
    env.reset(seed=seed)
    a = np.zeros(6) if action is None else action
    infos = []
    while True:
        _, _, terminated, truncated, info = env.step(a)
        infos.append(info)
        if terminated or truncated:
            return infos


def assert_same_trial(got, want) -> None:
    for name in TRUTH_FIELDS:
        np.testing.assert_array_equal(getattr(got.truth, name), getattr(want.truth, name))
    assert (got.twin_truth is None) == (want.twin_truth is None)
    if want.twin_truth is not None:
        for name in TRUTH_FIELDS:
            np.testing.assert_array_equal(getattr(got.twin_truth, name),
                                          getattr(want.twin_truth, name))
    for name in LABEL_FIELDS:
        np.testing.assert_array_equal(getattr(got.labels, name), getattr(want.labels, name))
    np.testing.assert_array_equal(got.qpos, want.qpos)
    np.testing.assert_array_equal(got.segment_index, want.segment_index)
    np.testing.assert_array_equal(got.event_index, want.event_index)
    assert got.perturbations == want.perturbations
    assert got.max_penetration_m == want.max_penetration_m
    assert got.warnings == want.warnings


@pytest.mark.parametrize("perturb", [True, False], ids=["perturbed", "clean"])
def test_zero_action_episode_is_simulate_trial_bit_for_bit(perturb):
    env = BedroomToWashroomEnv(speed="fast", perturb=perturb, psm_risk_cost_weight=0.0)
    infos = episode(env, seed=3)
    got = env.trial()
    want = simulate_trial(env.key, env.config.simulation)
    assert len(infos) == len(want.qpos) - 1  # one step per control interval, to the script's end
    assert_same_trial(got, want)
    if perturb:  # the live reward term saw the stumble's departure, the labels too
        assert want.labels.unsafe.any()
        assert any(i["unsafe"] for i in infos)
        assert infos[-1]["episode_labels"]["unsafe_fraction"] == pytest.approx(
            float(want.labels.unsafe.mean()))
    else:
        assert not any(i["unsafe"] for i in infos)
    env.close()


def test_the_env_honours_the_simulation_config():
    """A motion config of its own (no duration jitter) changes the episode; it is still exactly
    simulate_trial under that config."""
    config = SimulationConfig(motion=MotionConfig(duration_jitter=0.0, walk_speed_m_s=0.6))
    env = BedroomToWashroomEnv(speed="fast", perturb=True, psm_risk_cost_weight=0.0,
                               simulation=config)
    infos = episode(env, seed=5)
    got = env.trial()
    assert_same_trial(got, simulate_trial(env.key, config))
    default = simulate_trial(env.key)
    assert len(infos) != len(default.qpos) - 1  # another script: another length
    env.close()
    with pytest.raises(ValueError, match=r"simulation must be a sim\.trial\.SimulationConfig"):
        BedroomToWashroomEnv(simulation=MotionConfig())


def test_an_assisted_episode_departs_from_its_twin_which_is_the_unassisted_trial():
    """Pushing from the first step branches the twin off at t = 0: the twin is simulate_trial's
    unperturbed trial, the episode's truth is not."""
    env = BedroomToWashroomEnv(speed="fast", perturb=False, psm_risk_cost_weight=0.0,
                               max_force_n=1000.0, max_torque_nm=200.0)
    env.reset(seed=1)
    for _ in range(300):
        env.step(np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]))
    got = env.trial()
    clean = simulate_trial(env.key)
    assert env.run.branch == 0
    n = len(got.truth)
    np.testing.assert_array_equal(got.twin_truth.gyr, clean.truth.gyr[:n])
    assert not np.array_equal(got.truth.gyr, clean.truth.gyr[:n])
    assert got.labels.unsafe.any()
    env.close()


def test_the_live_departures_are_the_labels_formulas_bit_for_bit():
    """sim.labels.departures_at (one sample, Python floats: the env's live label) gives exactly
    the array functions' values, on a perturbed trial against its twin and on unnormalised,
    random quaternions."""
    from sim.labels import angular_velocity_departure, departures_at, orientation_departure
    from sim.trial import TrialKey

    trial = simulate_trial(TrialKey("p2", "fast", seed=4, perturb=True))
    a, b = trial.truth, trial.twin_truth
    rng = np.random.default_rng(9)  # test inputs
    qa = np.concatenate([a.quat_ws, rng.normal(size=(500, 4))])
    qb = np.concatenate([b.quat_ws, rng.normal(size=(500, 4))])
    ga = np.concatenate([a.gyr, rng.normal(scale=3.0, size=(500, 3))])
    gb = np.concatenate([b.gyr, rng.normal(scale=3.0, size=(500, 3))])
    got = np.array([departures_at(*rows) for rows in zip(qa.tolist(), ga.tolist(), qb.tolist(),
                                                         gb.tolist(), strict=True)])
    np.testing.assert_array_equal(got[:, 0], orientation_departure(qa, qb))
    np.testing.assert_array_equal(got[:, 1], angular_velocity_departure(qa, ga, qb, gb))
    assert got[: len(a.t), 0].max() > 0.1  # the stumble departs


def test_a_wrench_only_interval_steps_as_the_full_disturbance_ramp():
    """sim.world.World.step's shortcut for a disturbance that is only a wrench on
    NO_DISTURBANCE's zero arrays (the env's assistance) is bit for bit the ramp it skips (the same
    wrench with zero arrays of its own), through switches to and from no disturbance."""
    from sim.trial import TrialKey, TrialRun
    from sim.world import NO_DISTURBANCE, Disturbance

    rng = np.random.default_rng(2)  # test wrenches
    worlds = [TrialRun(TrialKey("p1", "fast", seed=2)).world for _ in range(2)]
    nu = NO_DISTURBANCE.ctrl_offset.shape[0]
    q = worlds[0].plan.pelvis_quat
    # the pelvis targets cover rows without a zero, with +0.0 and with -0.0 components
    assert (q != 0).all(axis=1).any() and ((q == 0) & np.signbit(q)).any()
    for k in range(worlds[0].n_intervals):
        wrench = None if k % 50 < 10 else rng.uniform(-100.0, 100.0, size=6)
        for world, shared in zip(worlds, (True, False), strict=True):
            d = None if wrench is None else Disturbance(
                wrench, *((NO_DISTURBANCE.pelvis_shift_w, NO_DISTURBANCE.pelvis_rotvec_w,
                           NO_DISTURBANCE.ctrl_offset) if shared
                          else (np.zeros(3), np.zeros(3), np.zeros(nu))))
            world.step(d)
    fast, full = worlds
    for name in ("quat_ws", "gyr", "acc", "pos_w"):
        np.testing.assert_array_equal(getattr(fast.truth(), name), getattr(full.truth(), name))
    np.testing.assert_array_equal(fast.qpos(), full.qpos())
    clean = TrialRun(TrialKey("p1", "fast", seed=2)).world
    clean.advance(clean.n_intervals)
    assert not np.array_equal(fast.truth().gyr, clean.truth().gyr)  # the wrenches acted
