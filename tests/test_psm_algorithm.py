"""Algorithm 1 pieces against hand-worked cases (index formulas, horizon search, guards)."""

import math

import numpy as np
import pytest

from psm.algorithm import (
    directional_index,
    directional_probability,
    estimate_force,
    estimate_gains,
    guarded,
    map_coordinate,
    nearest_probability,
    neighbourhood,
    predict,
    safest_neighbour,
)
from psm.config import PSMParams


def test_map_coordinate_is_the_inverse_of_the_node_formula():
    p = PSMParams()
    n = p.n_theta
    for i in (0, 7, n):
        theta = (p.theta_g_max - p.theta_g_min) * i / n + p.theta_g_min  # paper's θ_{g,k}
        assert map_coordinate(theta, p.theta_g_min, p.theta_g_max, n) == pytest.approx(i)
    # θ_g = 0 (upright) sits at u = 1 · 33 / (π/2 + 1) = 12.836
    assert map_coordinate(0.0, -1.0, math.pi / 2, 33) == pytest.approx(33 / (math.pi / 2 + 1))
    assert map_coordinate(1.25, 0.0, 2.5, 33) == pytest.approx(16.5)


def test_directional_index_rounds_towards_the_motion_and_clamps():
    assert directional_index(4.2, +0.1, 33) == 5
    assert directional_index(4.2, -0.1, 33) == 4
    assert directional_index(4.2, 0.0, 33) == 4  # Δ ≤ 0 → floor
    assert directional_index(-3.0, -1.0, 33) == 0
    assert directional_index(40.0, 1.0, 33) == 33


def test_prediction_literal_is_the_current_value_and_extrapolate_adds_delta():
    assert predict(0.3, 0.05, False) == pytest.approx(0.35)
    assert predict(0.3, 0.05, True) == pytest.approx(0.40)


def test_neighbourhood_horizon_two_is_floor_ceil():
    assert neighbourhood(4.3, 1.0, 2, 33) == (4, 5)
    assert neighbourhood(4.0, 1.0, 2, 33) == (4, 4)  # integral: one node
    assert neighbourhood(4.3, 1.0, 4, 33) == (3, 6)
    assert neighbourhood(4.3, 1.0, 3, 33) == (4, 6)  # odd extra node goes with the motion
    assert neighbourhood(4.3, -1.0, 3, 33) == (3, 5)
    assert neighbourhood(0.2, -1.0, 6, 33) == (0, 3)  # clamped at the edge


def _map():
    pmap = np.zeros((6, 6))
    pmap[2, 2] = 0.10
    pmap[3, 2] = 0.30
    pmap[2, 3] = 0.20
    pmap[3, 3] = 0.05
    pmap[5, 5] = 0.90
    return pmap


def test_safest_neighbour_picks_the_largest_of_the_2x2_block():
    p, i, j = safest_neighbour(_map(), 2.4, 2.6, 1.0, 1.0, 2, False)
    assert (p, i, j) == (0.30, 3, 2)


def test_larger_horizon_reaches_further():
    # block rows 1..4, cols 1..4 at horizon 4 from (2.4, 2.6) still excludes (5, 5) ...
    assert safest_neighbour(_map(), 2.4, 2.6, 1.0, 1.0, 4, False)[1:] == (3, 2)
    # ... horizon 6 reaches it
    assert safest_neighbour(_map(), 2.4, 2.6, 1.0, 1.0, 6, False) == (0.90, 5, 5)


def test_ties_go_to_the_nearest_node():
    pmap = np.zeros((4, 4))
    pmap[1, 1] = pmap[2, 2] = 0.5
    assert safest_neighbour(pmap, 1.8, 1.7, 1.0, 1.0, 2, False)[1:] == (2, 2)
    assert safest_neighbour(pmap, 1.2, 1.3, 1.0, 1.0, 2, False)[1:] == (1, 1)


def test_all_zero_block_returns_zero_for_the_fallback_and_overflow_blocks_are_empty():
    assert safest_neighbour(_map(), 0.5, 0.5, 1.0, 1.0, 2, False)[0] == 0.0
    assert safest_neighbour(_map(), 0.5, 7.0, 1.0, 1.0, 2, True) == (-1.0, -1, -1)
    # F: ω beyond the map uses the last column
    assert safest_neighbour(_map(), 5.0, 9.0, 1.0, 1.0, 2, False) == (0.90, 5, 5)


def test_nearest_and_directional_probability():
    pmap = _map()
    assert nearest_probability(pmap, 2.6, 2.4, False) == 0.30
    assert nearest_probability(pmap, 5.0, 8.0, True) == 0.0
    assert nearest_probability(pmap, 5.0, 8.0, False) == 0.90
    assert directional_probability(pmap, 2.4, 2.4, 1.0, -1.0, False) == 0.30  # (ceil, floor)


def test_force_estimate_and_gains_by_hand():
    m_b, l_b, j, g = 20.0, 0.2, 0.4, 9.8
    # literal prediction: ω̂ = ω̃_s, inertia term 0, F̂ = m g sin θ̂
    f_static = estimate_force(0.5, 1.0, 1.0, 0.01, m_b, l_b, j, g)
    assert f_static == pytest.approx(m_b * g * math.sin(0.5))
    # extrapolated: inertia (0.4 + 0.8)·0.2/0.1 / 0.2 = 12 N on top
    f = estimate_force(0.0, 1.2, 1.0, 0.1, m_b, l_b, j, g)
    assert f == pytest.approx(12.0)
    k_s, b_s = estimate_gains(10.0, 0.5, 2.0, 0.5, 0.0779, 0.0758, 0.95, 1.0)
    assert k_s == pytest.approx(10.0 / 0.5 / 0.25)
    assert b_s == pytest.approx(10.0 / 2.0 * 2.0 / 0.125)
    # guard: θ̂ = 0 → one bin width; P clipped at 0.95
    k_s, b_s = estimate_gains(10.0, 0.0, 0.0, 0.99, 0.1, 0.2, 0.95, 1.0)
    assert k_s == pytest.approx(10.0 / 0.1 / 0.05**2)
    assert b_s == pytest.approx(10.0 / 0.2 * 2.0 / 0.05**3)
    # negative gains are clipped to 0; times_l_b scales
    assert estimate_gains(-5.0, 0.5, 1.0, 0.0, 0.1, 0.1, 0.95, 1.0) == (0.0, 0.0)
    assert estimate_gains(10.0, 0.5, 2.0, 0.0, 0.1, 0.1, 0.95, 0.2)[0] == pytest.approx(4.0)
    assert guarded(-0.01, 0.1) == -0.1 and guarded(0.0, 0.1) == 0.1
