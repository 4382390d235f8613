"""The speed work's fast paths give what the plain paths give, bit for bit.

``PSM.step``'s sample check (``psm.model._checked_vector``) against ``psm.errors.vector3``; the
lazily read ``Estimate`` fields against the kernel's output row; the angle wrap without ``fmod``
against the modulo it replaces. (The whole chain's bit-identity is ``tests/test_checksums.py``.)
"""

import copy
import math
import pickle

import numpy as np
import pytest
from numba import njit

from psm.errors import OptionError
from psm.kernel import N_OUT, OUT
from psm.levels import LEVELS
from psm.model import Estimate, _checked_vector
from psm.pendulum import wrap_scalar


@njit(cache=False)
def _wrap_by_modulo(a):
    return math.pi - (math.pi - a) % (2.0 * math.pi)


@njit(cache=False)
def _mismatches(x):
    bad = 0
    for a in x:
        r1 = _wrap_by_modulo(a)
        r2 = wrap_scalar(a)
        same = r1 == r2 and math.copysign(1.0, r1) == math.copysign(1.0, r2)
        if not same and not (math.isnan(r1) and math.isnan(r2)):
            bad += 1
    return bad


def test_wrap_without_fmod_is_the_modulo_bit_for_bit():
    rng = np.random.default_rng(0)
    edges = [math.pi, -math.pi, 0.0, -0.0, np.nextafter(math.pi, 4.0),
             np.nextafter(-math.pi, 0.0), np.nextafter(-math.pi, -4.0), 3 * math.pi,
             -3 * math.pi, 1e300, -1e300, 5e-324, np.inf, -np.inf, np.nan]
    x = np.concatenate([rng.uniform(-10.0, 10.0, 200_000), rng.uniform(-3.2, 3.2, 200_000),
                        edges])
    assert _mismatches(x) == 0


def test_checked_vector_fast_path_matches_vector3():
    rows = np.asfortranarray(np.arange(12, dtype=float).reshape(4, 3))
    row = rows[1]  # a strided (non-contiguous) row: copied, as vector3 copies it
    arr, values = _checked_vector(row, "Sample.acc", 0.0)
    assert arr.flags.c_contiguous and arr is not row
    np.testing.assert_array_equal(arr, row)
    assert values == row.tolist()
    contiguous = np.array([1.0, 2.0, 3.0])
    assert _checked_vector(contiguous, "Sample.acc", 0.0)[0] is contiguous
    for other in ([1, 2, 3], np.array([1, 2, 3]), (1.5, 2.5, 3.5)):
        arr, values = _checked_vector(other, "Sample.gyr", 0.0)
        assert arr.dtype == np.float64 and values == [float(v) for v in other]
    big = np.array([1e308, 1e308, 0.0])  # finite, but its sum overflows: the slow path accepts
    assert _checked_vector(big, "Sample.mag", 0.0)[1] == big.tolist()


@pytest.mark.parametrize("bad", [np.array([0.0, np.nan, 1.0]), np.array([np.inf, 0.0, 0.0]),
                                 np.array([np.inf, -np.inf, 0.0]), np.zeros(4), "abc"])
def test_checked_vector_refuses_what_vector3_refuses(bad):
    with pytest.raises(OptionError, match=r"Sample\.acc at t=0\.5 s"):
        _checked_vector(bad, "Sample.acc", 0.5)


def test_estimate_fields_are_the_output_row():
    values = np.arange(N_OUT, dtype=float)
    values[OUT.level_theta], values[OUT.level_omega] = 2.0, 1.0
    values[OUT.gap], values[OUT.warmup] = 1.0, 0.0
    est = Estimate(3.25, values)
    assert est.t == 3.25 and est.values is values
    np.testing.assert_array_equal(est.theta_m, values[OUT.theta_m_x:OUT.theta_m_x + 3])
    np.testing.assert_array_equal(est.tau_hat, values[OUT.tau_hat_x:OUT.tau_hat_x + 3])
    np.testing.assert_array_equal(est.theta_psm, values[OUT.theta_psm_x:OUT.theta_psm_x + 3])
    for name in ("theta_g", "omega", "p_k", "k_hat", "b_hat", "e_theta", "E_omega"):
        assert getattr(est, name) == values[getattr(OUT, name)]
    assert (est.level_theta, est.level_omega) == (LEVELS[2], LEVELS[1])
    assert bool(est.gap) and not bool(est.warmup)
    assert list(est._asdict()) == list(Estimate._fields)
    with pytest.raises(AttributeError, match="no field 'nope'"):
        _ = est.nope
    for clone in (pickle.loads(pickle.dumps(est)), copy.deepcopy(est)):
        assert clone.t == est.t and clone.level_theta == est.level_theta
        np.testing.assert_array_equal(clone.values, values)
