"""The kernels' code selectors (``psm.kernel.code_selectors``) say what the option codes say.

The selectors choose which code numba compiles (docs/performance.md, "Cold start"); a selector
that disagreed with its option would silently run another integrator, error metric, safe-node
rule, torque reading, Euler sequence or pendulum form, so each is checked against the set-up
that should switch it on, and the default set-up switches none on.
"""

from __future__ import annotations

import pytest

from psm.config import PSMParams
from psm.integrate import IntegratorConfig
from psm.kernel import CodeSelectors
from psm.model import PSM

CASES = [
    ({}, {}, ()),
    ({}, {"method": "kb_euler"}, ("kb_euler",)),
    ({}, {"method": "rk4"}, ("rk4",)),
    ({"error_metric": "geodesic"}, {}, ("geodesic",)),
    ({"safe_node": "bilinear"}, {}, ("bilinear",)),
    ({"torque": "moment"}, {}, ("moment",)),
    ({"euler_sequence": "zyx"}, {}, ("zyx",)),
    ({"euler_sequence": "zyx", "pendulum_variant": "paper"}, {}, ("zyx", "paper")),
]


@pytest.mark.parametrize(("params", "integrator", "chosen"), CASES)
def test_selectors_follow_the_options(params, integrator, chosen):
    psm = PSM(rate_hz=100.0, params=PSMParams(**params), integrator=IntegratorConfig(**integrator))
    selectors = psm._selectors
    assert isinstance(selectors, CodeSelectors)
    for field in CodeSelectors._fields:
        assert getattr(selectors, field) is (True if field in chosen else None), field
