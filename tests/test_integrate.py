"""The interval integrator (psm.integrate) against a tight solve_ivp Radau reference.

The reference ``tests/data/integrator_radau_reference.npz`` is the docs/paper_audit.md §2 experiment
(10 s; θ_m = [0.15 sin 2π0.3t, 0.3(1 − cos 2π0.25t), 0.8 sin 2π0.15t]; inputs held per interval;
τ = G(θ_m); stiff gains K̂ = K_c + 200, B̂ = B_c + 600) integrated with Radau at rtol 1e-10,
atol 1e-12 (100 s of CPU, hence stored).  ``test_reference_file_is_current`` recomputes its first
second live, so a change of the model cannot leave a stale reference behind.  Regenerate with
``python tests/test_integrate.py``.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from integrator_experiment import (
    notes_trajectory,
    simulate_held_inputs,
    stiff_gains,
    table1_model,
)

from psm.integrate import (
    INTERVAL_WORK,
    IntegratorConfig,
    integrate_interval,
    interval_kernel,
    method_selectors,
)
from psm.pendulum import variant_selectors

REFERENCE = Path(__file__).parent / "data" / "integrator_radau_reference.npz"
RATES_HZ = (10, 15, 100)
ZERO = np.zeros(3)


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {key: data[key] for key in data.files}


@pytest.mark.parametrize("rate_hz", RATES_HZ)
def test_default_integrator_matches_radau_within_0p01_deg(reference, rate_hz):
    """Measured max |θ − θ_radau| over 10 s: 8.1e-5° (10 Hz), 8.0e-5° (15 Hz), 3.0e-5° (100 Hz)."""
    K, B = stiff_gains()
    theta, _, clamps = simulate_held_inputs(rate_hz=rate_hz, duration_s=10.0, K=K, B=B,
                                            model=table1_model(), config=IntegratorConfig())
    ref = reference[f"theta_{rate_hz}hz"]
    assert theta.shape == ref.shape and clamps == 0
    err_deg = np.degrees(np.abs(theta - ref).max())
    assert err_deg < 0.01, f"max error {err_deg:.2e} deg at {rate_hz} Hz"


@pytest.mark.parametrize(("rate_hz", "seconds"), [(10, 1.0), (15, 1.0), (100, 0.3)])
def test_reference_file_is_current(reference, rate_hz, seconds):
    """The stored Radau run (rtol 1e-10) agrees with a live Radau run (rtol 1e-8) of the current
    model: both the file and the reference tolerance are good to far below 0.01°."""
    K, B = stiff_gains()
    live = IntegratorConfig(method="radau", radau_rtol=1e-8, radau_atol=1e-10)
    theta, _, _ = simulate_held_inputs(rate_hz=rate_hz, duration_s=seconds, K=K, B=B,
                                       model=table1_model(), config=live)
    ref = reference[f"theta_{rate_hz}hz"][: len(theta)]
    assert np.degrees(np.abs(theta - ref).max()) < 1e-5


def test_one_explicit_step_per_sample_diverges():
    """Why the substeps and the implicit scheme: RK4 with one step per 10 Hz sample (and even with
    5 ms substeps) blows up with the stiff gains (docs/paper_audit.md §2)."""
    K, B = stiff_gains()
    for step in (0.1, 0.005):
        rk4 = IntegratorConfig(method="rk4", first_substep_s=step, max_substep_s=step)
        try:
            theta, _, _ = simulate_held_inputs(rate_hz=10, duration_s=2.0, K=K, B=B,
                                               model=table1_model(), config=rk4)
        except FloatingPointError:  # the kernel's report of a non-finite state
            continue
        assert not np.all(np.abs(theta) < 10.0)  # diverged without reaching inf


def test_radau_method_agrees_with_ros2_on_one_interval():
    model = table1_model()
    K, B = stiff_gains()
    theta_m, dtheta_m = notes_trajectory(np.array([2.3]))
    args = dict(theta_m=theta_m[0], dtheta_m=dtheta_m[0], K=K, B=B, tau=np.array([1.0, -2.0, 0.5]),
                dt=0.1, model=model)
    start, rate = theta_m[0] + [0.02, -0.01, 0.05], dtheta_m[0] + [0.3, 0.0, -0.2]
    ros2 = integrate_interval(start, rate, **args)
    radau = integrate_interval(start, rate, config=IntegratorConfig(method="radau"), **args)
    np.testing.assert_allclose(ros2[0], radau[0], atol=math.radians(1e-4))
    np.testing.assert_allclose(ros2[1], radau[1], atol=1e-4)


@pytest.mark.parametrize("method", ["ros2", "kb_euler", "rk4", "radau"])
def test_gimbal_lock_clamp_flags(method):
    """θ_m pitch beyond the 85° limit: θy stops at the limit, the flag is raised, nothing is NaN;
    the same motion with θ_m inside the limit raises no flag.  RK4 is explicit, so it gets a
    substep inside its stability limit at the stop (0.1 ms < 2.785/|λ(85°)| = 0.13 ms, see
    ``test_rk4_beyond_its_stability_limit_raises_instead_of_returning_nan``)."""
    model = table1_model()
    config = IntegratorConfig(method=method, first_substep_s=0.0001 if method == "rk4" else 0.0005,
                              max_substep_s=0.0001 if method == "rk4" else 0.005)
    K, B = np.array([500.0, 500.0, 1200.0]), np.array([40.0, 40.0, 60.0])
    limit = config.pitch_limit_rad
    for target, expect in ((math.radians(89.0), True), (math.radians(70.0), False)):
        theta, dtheta = np.array([0.1, math.radians(60.0), 0.2]), ZERO
        theta_m = np.array([0.1, target, 0.2])
        flags = []
        for _ in range(10):
            theta, dtheta, clamped = integrate_interval(
                theta, dtheta, theta_m=theta_m, dtheta_m=ZERO, K=K, B=B, tau=ZERO, dt=0.05,
                model=model, config=config)
            flags.append(clamped)
            assert np.all(np.isfinite(theta)) and np.all(np.isfinite(dtheta))
            assert abs(theta[1]) <= limit + 1e-12
        assert any(flags) == expect
        if expect:
            assert theta[1] == pytest.approx(limit)


def test_kernel_clamp_agrees_with_the_radau_constraint_reference():
    """At the pitch stop the kernels clamp after each substep (θ̇y outward set to 0); the Radau
    reference holds θy as a unilateral constraint.  Over 0.5 s pressed against the stop while
    roll and yaw move, they agree: measured max difference 0.010° / 0.005° / 0.043° (x, y, z)
    for ROS2, 0.047° in yaw for RK4 at 0.1 ms (the clamp is first order in the substep)."""
    model = table1_model()
    K, B = np.array([500.0, 500.0, 1200.0]), np.array([40.0, 40.0, 60.0])
    theta_m = np.array([0.3, math.radians(89.0), -0.2])
    runs = {}
    for method in ("ros2", "rk4", "radau"):
        step = 0.0001 if method == "rk4" else 0.0005
        config = IntegratorConfig(method=method, first_substep_s=step,
                                  max_substep_s=step if method == "rk4" else 0.005)
        theta, dtheta, states = np.array([0.1, math.radians(60.0), 0.2]), ZERO, []
        for _ in range(10):
            theta, dtheta, _ = integrate_interval(theta, dtheta, theta_m=theta_m, dtheta_m=ZERO,
                                                  K=K, B=B, tau=ZERO, dt=0.05, model=model,
                                                  config=config)
            states.append(theta)
        runs[method] = np.array(states)
    for method in ("ros2", "rk4"):
        assert np.degrees(np.abs(runs[method] - runs["radau"]).max()) < 0.1, method


def _fastest_pole(model, theta, K, B):
    """|λ|max [1/s] of the linearised pendulum (frozen M, stiffness K + ∂G/∂θ, damping B)."""
    from psm.pendulum import gravity_stiffness, mass_matrix

    m_inv = np.linalg.inv(mass_matrix(theta, model))
    jac = np.block([[np.zeros((3, 3)), np.eye(3)],
                    [-m_inv @ (np.diag(K) + gravity_stiffness(theta, model)),
                     -m_inv @ np.diag(B)]])
    return np.abs(np.linalg.eigvals(jac)).max()


def test_rk4_beyond_its_stability_limit_raises_instead_of_returning_nan():
    """Why RK4 needs tiny substeps near gimbal lock: the fastest pole grows like 1/cos²θy, from
    568 s⁻¹ at 60° to 2.1e4 s⁻¹ at the 85° stop (Table I gains), so RK4's limit
    h < 2.785/|λ| falls from 4.9 ms to 0.13 ms.  With 0.5 ms substeps it diverges on the way to
    the stop, and the kernel says so instead of returning NaN; ROS2 at 5 ms does not."""
    model = table1_model()
    K, B = np.array([500.0, 500.0, 1200.0]), np.array([40.0, 40.0, 60.0])
    stop = np.array([0.1, IntegratorConfig().pitch_limit_rad, 0.2])
    assert 0.1e-3 < 2.785 / _fastest_pole(model, stop, K, B) < 0.5e-3
    assert 2.785 / _fastest_pole(model, np.array([0.1, math.radians(60.0), 0.2]), K, B) > 4e-3
    rk4 = IntegratorConfig(method="rk4", first_substep_s=0.0005, max_substep_s=0.0005)
    theta, dtheta = np.array([0.1, math.radians(60.0), 0.2]), ZERO
    args = dict(theta_m=np.array([0.1, math.radians(89.0), 0.2]), dtheta_m=ZERO, K=K, B=B,
                tau=ZERO, dt=0.05, model=model)
    with pytest.raises(FloatingPointError, match="ros2"):
        for _ in range(10):
            theta, dtheta, _ = integrate_interval(theta, dtheta, config=rk4, **args)
    theta, dtheta = np.array([0.1, math.radians(60.0), 0.2]), ZERO
    for _ in range(10):
        theta, dtheta, _ = integrate_interval(theta, dtheta, **args)
    assert np.all(np.isfinite(theta)) and theta[1] == pytest.approx(stop[1])


@pytest.mark.parametrize("variant", ["consistent", "paper"])
def test_exact_upright_start_is_finite_and_at_rest(variant):
    model = table1_model(variant)
    K, B = stiff_gains()
    theta, dtheta, clamped = integrate_interval(ZERO, ZERO, theta_m=ZERO, dtheta_m=ZERO, K=K, B=B,
                                                tau=ZERO, dt=0.1, model=model)
    np.testing.assert_array_equal(theta, ZERO)
    np.testing.assert_array_equal(dtheta, ZERO)
    assert not clamped


def test_bit_identical_repeat_and_aliasing_allowed():
    model = table1_model()
    K, B = stiff_gains()
    theta_m, dtheta_m = notes_trajectory(np.array([4.1]))
    start, rate = theta_m[0] + 0.03, dtheta_m[0] - 0.1
    tau = np.array([0.5, 1.0, -0.3])
    first = integrate_interval(start, rate, theta_m=theta_m[0], dtheta_m=dtheta_m[0], K=K, B=B,
                               tau=tau, dt=1 / 15, model=model)
    second = integrate_interval(start, rate, theta_m=theta_m[0], dtheta_m=dtheta_m[0], K=K, B=B,
                                tau=tau, dt=1 / 15, model=model)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    th, v = start.copy(), rate.copy()  # in place: th_out is th0, v_out is v0
    opts = IntegratorConfig().as_array()
    p = model.as_array()
    interval_kernel(th, v, theta_m[0], dtheta_m[0], K, B, tau, 1 / 15, p, opts, th, v,
                    np.empty(INTERVAL_WORK), *method_selectors(opts), *variant_selectors(p))
    np.testing.assert_array_equal(th, first[0])
    np.testing.assert_array_equal(v, first[1])


def test_yaw_returned_wrapped():
    model = table1_model()
    K, B = stiff_gains()
    theta_m = np.array([0.0, 0.0, -math.pi + 0.01])
    theta, _, _ = integrate_interval(np.array([0.0, 0.0, math.pi - 0.01]), ZERO, theta_m=theta_m,
                                     dtheta_m=ZERO, K=K, B=B, tau=ZERO, dt=0.1, model=model)
    assert -math.pi < theta[2] <= math.pi
    # pulled across the seam towards θ_m (0.02 rad away), not the long way round
    assert abs(((theta[2] - theta_m[2] + math.pi) % (2 * math.pi)) - math.pi) < 0.02


def test_bad_options_raise_naming_the_field():
    with pytest.raises(ValueError, match="method"):
        IntegratorConfig(method="euler")
    with pytest.raises(ValueError, match="max_substep_s"):
        IntegratorConfig(max_substep_s=0.0)
    with pytest.raises(ValueError, match="first_substep_s"):
        IntegratorConfig(first_substep_s=0.1, max_substep_s=0.01)
    with pytest.raises(ValueError, match="pitch_limit_rad"):
        IntegratorConfig(pitch_limit_rad=2.0)
    with pytest.raises(ValueError, match="compiled"):
        IntegratorConfig(method="radau").as_array()
    with pytest.raises(ValueError, match="dt"):
        integrate_interval(ZERO, ZERO, theta_m=ZERO, dtheta_m=ZERO, K=ZERO, B=ZERO, tau=ZERO,
                           dt=0.0, model=table1_model())


def _regenerate_reference() -> None:
    K, B = stiff_gains()
    arrays = {}
    for rate_hz in RATES_HZ:
        theta, dtheta, _ = simulate_held_inputs(rate_hz=rate_hz, duration_s=10.0, K=K, B=B,
                                                model=table1_model(),
                                                config=IntegratorConfig(method="radau"))
        arrays[f"theta_{rate_hz}hz"], arrays[f"dtheta_{rate_hz}hz"] = theta, dtheta
    tmp = REFERENCE.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(REFERENCE)


if __name__ == "__main__":
    _regenerate_reference()
