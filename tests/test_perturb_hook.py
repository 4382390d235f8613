"""PerturbationHook computes its arrays from just before the first onset: every interval's
disturbance equals the one from arrays over the whole trial (each kind)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from sim.perturb import KINDS, PerturbationConfig, disturbance_arrays
from sim.trial import SimulationConfig, TrialKey, TrialRun


@pytest.mark.parametrize("kind", KINDS)
def test_hook_arrays_equal_the_whole_trials(kind):
    run = TrialRun(TrialKey("p3", "fast", seed=6, perturb=True),
                   SimulationConfig(perturbation=PerturbationConfig(kinds=(kind,))))
    hook, dt = run.hook, run.control_dt
    n = len(hook.active)
    boundaries = np.arange(n + 1) * dt
    force, _, _, _ = disturbance_arrays(hook.perturbations, run.plan, hook.body_mass_kg,
                                        boundaries[:-1] + 0.5 * dt)
    _, shift, rotvec, offset = disturbance_arrays(hook.perturbations, run.plan,
                                                  hook.body_mass_kg, boundaries)
    active = (np.any(force != 0, axis=1) | np.any(shift[1:] != 0, axis=1)
              | np.any(rotvec[1:] != 0, axis=1) | np.any(offset[1:] != 0, axis=1))
    np.testing.assert_array_equal(hook.active & ~hook._slippery, active & ~hook._slippery)
    assert hook.first_interval() > 2
    for k in range(n):
        d = hook.disturbance(SimpleNamespace(interval=k, control_dt=dt))
        if d is None:
            assert not active[k] or hook._slippery[k]
            continue
        np.testing.assert_array_equal(d.wrench_w[:3], force[k])
        np.testing.assert_array_equal(d.pelvis_shift_w, shift[k + 1])
        np.testing.assert_array_equal(d.pelvis_rotvec_w, rotvec[k + 1])
        np.testing.assert_array_equal(d.ctrl_offset, offset[k + 1])
