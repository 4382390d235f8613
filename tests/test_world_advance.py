"""World.advance (quiet intervals in one mujoco.rollout call) is bit for bit World.step(None),
also across a MuJoCo warning (rollout stops there; the world steps those intervals again one by
one); World.fork gives an independent world that steps on exactly as the original would."""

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
    """Absurd actuator gains make the physics blow up (MuJoCo warns of bad accelerations)."""
    models = []
    for _ in range(2):
        model = build_model(get_participant("p2"))
        model.actuator_gainprm[:, 0] *= 1e7
        model.actuator_biasprm[:, 1] *= 1e7
        models.append(model)
    stepped, advanced = _world(models[0]), _world(models[1])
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
