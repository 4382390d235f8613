"""World.advance (quiet intervals in one mujoco.rollout call) is bit for bit World.step(None),
and World.step_block (disturbed intervals, one rollout call per stretch of equal foot friction)
bit for bit World.step of each, also across a MuJoCo warning (rollout stops there; the world
steps those intervals again one by one); World.fork gives an independent world that steps on
exactly as the original would."""

from __future__ import annotations

import numpy as np
import pytest

from sim.motions import plan_motion
from sim.participants import get_participant
from sim.seeding import stream
from sim.trial import TrialKey
from sim.world import Disturbance, World, build_model


def _world(model=None) -> World:
    participant = get_participant("p2")
    model = model if model is not None else build_model(participant)
    key = TrialKey("p2", "fast", seed=4)
    plan = plan_motion(participant, "fast", stream(key.seed_sequence(), "motion"),
                       dt=model.opt.timestep)
    return World(model, plan)


def _blowing_up_model():
    """Absurd actuator gains make the physics blow up (MuJoCo warns of bad accelerations)."""
    model = build_model(get_participant("p2"))
    model.actuator_gainprm[:, 0] *= 1e7
    model.actuator_biasprm[:, 1] *= 1e7
    return model


def _same(a: World, b: World) -> None:
    np.testing.assert_array_equal(a.truth().acc, b.truth().acc)
    np.testing.assert_array_equal(a.truth().quat_ws, b.truth().quat_ws)
    np.testing.assert_array_equal(a.qpos(), b.qpos())
    np.testing.assert_array_equal(a.data.qvel, b.data.qvel)
    np.testing.assert_array_equal(a.max_penetration_m, b.max_penetration_m)
    assert a.warnings() == b.warnings()


def test_advance_is_step_none_bit_for_bit_also_after_a_disturbance():
    push = Disturbance(np.array([80.0, 0, 0, 0, 0, 0]), np.zeros(3), np.zeros(3), np.zeros(18))
    stepped, advanced = _world(), _world()
    for w in (stepped, advanced):
        for _ in range(200):
            w.step()
        w.step(push)  # the next interval ramps back from it
    for _ in range(300):
        stepped.step(None)
    advanced.advance(120)
    advanced.advance(180)
    assert stepped.interval == advanced.interval == 501
    _same(stepped, advanced)
    advanced.advance(advanced.n_intervals - advanced.interval)
    assert advanced.done
    with pytest.raises(ValueError, match="intervals must be an integer"):
        advanced.advance(1)


def test_advance_across_a_mujoco_warning_counts_it_as_stepping_does():
    stepped, advanced = _world(_blowing_up_model()), _world(_blowing_up_model())
    for _ in range(60):
        stepped.step(None)
    advanced.advance(60)
    assert stepped.warnings(), "the test needs a warning"
    np.testing.assert_array_equal(stepped.truth().acc, advanced.truth().acc)
    np.testing.assert_array_equal(stepped.qpos(), advanced.qpos())
    assert stepped.warnings() == advanced.warnings()


def test_fork_is_independent_and_steps_on_as_the_original():
    world = _world()
    world.advance(150)
    twin = world.fork()
    assert twin.interval == world.interval and twin.model is not world.model
    np.testing.assert_array_equal(twin.truth().gyr, world.truth().gyr)
    slippery = Disturbance(np.zeros(6), np.zeros(3), np.zeros(3), np.zeros(18),
                           np.array([0.05, 0.05]))
    other = world.fork()
    other.step(slippery)  # changes other's model only
    assert other.model.geom_friction[other._foot_geoms, 0].tolist() == [0.05, 0.05]
    assert twin.model.geom_friction[twin._foot_geoms, 0].tolist() != [0.05, 0.05]
    world.advance(100)
    twin.advance(100)
    _same(world, twin)


def _stumble(n: int, rng: np.random.Generator, slip_from: int | None = None) -> list:
    """``n`` intervals of a made-up stumble: a thorax force, a pelvis shift and rotation and
    reference offsets that change every interval; from ``slip_from`` on a slippery left foot,
    that gets less slippery halfway through the rest."""
    out = []
    for k in range(n):
        friction = None
        if slip_from is not None and k >= slip_from:
            friction = np.array([0.05 if k < (slip_from + n) // 2 else 0.2, 1.0])
        out.append(Disturbance(np.r_[rng.normal(0.0, 30.0, 3), 0.0, 0.0, 0.0],
                               rng.normal(0.0, 0.01, 3), rng.normal(0.0, 0.02, 3),
                               rng.normal(0.0, 0.02, 18), friction))
    return out


@pytest.mark.parametrize("slip_from", [None, 5])
def test_step_block_is_step_of_each_bit_for_bit(slip_from):
    stumble = _stumble(40, np.random.default_rng(7), slip_from)
    stepped, blocked = _world(), _world()
    for w in (stepped, blocked):
        w.advance(250)
    for x in stumble:
        stepped.step(x)
    blocked.step_block(stumble)
    assert stepped.interval == blocked.interval == 290
    _same(stepped, blocked)
    np.testing.assert_array_equal(stepped.data.xfrc_applied, blocked.data.xfrc_applied)
    np.testing.assert_array_equal(stepped.model.geom_friction, blocked.model.geom_friction)
    for w in (stepped, blocked):  # ramps back from the last one, friction back to the model's
        w.advance(60)
    _same(stepped, blocked)
    np.testing.assert_array_equal(stepped.model.geom_friction, blocked.model.geom_friction)


def test_step_block_takes_steps_shortcuts_one_by_one_and_checks_its_length():
    """An interval with only a wrench (the env's assistance) or nothing acting is what step's
    shortcuts do; the block steps those one by one, with the same result."""
    zero = Disturbance.zero()
    wrench = Disturbance(np.array([40.0, 0, 0, 0, 0, 0]), zero.pelvis_shift_w,
                         zero.pelvis_rotvec_w, zero.ctrl_offset)
    block = [None, wrench, wrench, *_stumble(3, np.random.default_rng(1)), None, None]
    stepped, blocked = _world(), _world()
    for x in block:
        stepped.step(x)
    blocked.step_block(block)
    _same(stepped, blocked)
    with pytest.raises(ValueError, match="disturbances for the"):
        blocked.step_block([None] * (blocked.n_intervals - blocked.interval + 1))


def test_step_block_across_a_mujoco_warning_counts_it_as_stepping_does():
    stumble = _stumble(30, np.random.default_rng(3), slip_from=10)
    stepped, blocked = _world(_blowing_up_model()), _world(_blowing_up_model())
    for x in stumble:
        stepped.step(x)
    blocked.step_block(stumble)
    assert stepped.warnings(), "the test needs a warning"
    np.testing.assert_array_equal(stepped.truth().acc, blocked.truth().acc)
    np.testing.assert_array_equal(stepped.qpos(), blocked.qpos())
    assert stepped.warnings() == blocked.warnings()
