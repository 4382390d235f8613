"""The magnetic environment: geomagnetic field of the place, iron as magnetised spheres, and
what walking past the room's iron does to the measured field."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim.bno055 import (
    MagneticEnvironmentConfig,
    field_at,
    geomagnetic_field_enu,
    preset,
    room_iron,
    simulate,
)
from sim.bno055.magnetic import dipole_moment, sphere_field
from sim.bno055.synthetic_truth import path_truth

BED_EDGE = (0.0, -0.8, 1.2)
DOOR = (1.7, -2.4, 1.2)
TOILET_SEATED = (1.7, -3.85, 0.9)


def test_geomagnetic_field_has_the_configured_intensity_inclination_and_declination():
    env = MagneticEnvironmentConfig()
    b = geomagnetic_field_enu(env)
    assert np.linalg.norm(b) == pytest.approx(47.987, abs=1e-9)
    assert np.degrees(np.arctan2(-b[2], np.hypot(b[0], b[1]))) == pytest.approx(52.49)
    assert np.degrees(np.arctan2(b[0], b[1])) == pytest.approx(-8.53)  # west of north
    other = geomagnetic_field_enu(
        MagneticEnvironmentConfig(intensity_ut=30.0, inclination_deg=-30.0, declination_deg=10.0)
    )
    assert other[2] > 0 and other[0] > 0  # southern-hemisphere field points up; east declination


def test_sphere_field_is_the_textbook_dipole_outside_and_uniform_inside():
    m = np.array([0.0, 0.0, 1.0])  # A·m²
    points = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, -2.0], [0.0, 0.1, 0.1]])
    b = sphere_field(m, np.zeros(3), 0.5, points)
    # mu0/4pi = 1e-7 T m/A: on the axis 2 m 1e-7 / r^3, on the equator -m 1e-7 / r^3 (in µT: x1e6)
    np.testing.assert_allclose(b[0], [0, 0, 0.2], atol=1e-12)
    np.testing.assert_allclose(b[1], [0, 0, -0.1], atol=1e-12)
    np.testing.assert_allclose(b[2], [0, 0, 0.2 / 8.0], atol=1e-12)
    np.testing.assert_allclose(b[3], [0, 0, 0.2 / 0.5**3], atol=1e-12)  # (2/3) mu0 M inside


def test_induced_moment_follows_the_geomagnetic_field():
    dipole = dataclasses.replace(room_iron()[0], remanent_moment_am2=(0.0, 0.0, 0.0))
    b = geomagnetic_field_enu(MagneticEnvironmentConfig())
    m = dipole_moment(dipole, b)
    np.testing.assert_allclose(m / np.linalg.norm(m), b / np.linalg.norm(b), atol=1e-12)
    # |m| = chi V |B| / mu0
    expected = dipole.chi_volume_m3 * np.linalg.norm(b) * 1e-6 / (4e-7 * np.pi)
    assert np.linalg.norm(m) == pytest.approx(expected)


def test_the_field_changes_along_the_walk_by_the_stated_amounts():
    """Iron disturbance |B - B_geo| at the waypoints of the walk, and the model's answer that we
    state in the README: 0.22 µT at the bed edge (1.2 m from the bed frame), 0.22 µT in the door
    (1.3 m from the radiator), 0.47 µT seated on the toilet (0.8 m above the pipes), 3.5 µT lying
    on the mattress. The dipole field falls as r^-3, so metres from the iron it is a fraction of a
    µT: a heading error below 1 deg against the 29 µT horizontal field of Sendai."""
    env = MagneticEnvironmentConfig(iron=room_iron())
    b_geo = geomagnetic_field_enu(env)
    points = np.array([BED_EDGE, DOOR, TOILET_SEATED, (0.0, 0.0, 0.65)])
    disturbance = np.linalg.norm(field_at(env, points) - b_geo, axis=1)
    np.testing.assert_allclose(disturbance, [0.22, 0.22, 0.47, 3.5], atol=0.01 + 0.01 * 3.5)
    horizontal = field_at(env, points)[:, :2]
    heading_error = np.degrees(
        np.abs(np.arctan2(horizontal[:, 0], horizontal[:, 1]) - np.arctan2(b_geo[0], b_geo[1]))
    )
    assert np.all(heading_error[:3] < 1.0)
    # and with no iron the field is the same everywhere
    np.testing.assert_allclose(
        field_at(MagneticEnvironmentConfig(), points), np.tile(b_geo, (4, 1))
    )


def test_walking_past_the_iron_changes_the_measured_field():
    """A bno055 device (hard and soft iron, misalignment, noise) walked from the bed edge through
    the door to the toilet: the change of its (hard-iron biased) reading between the dwell points
    equals the true change of the field there, 0.61 µT from bed edge to toilet seat."""
    truth = path_truth(np.array([BED_EDGE, DOOR, TOILET_SEATED]), move_s=3.0, dwell_s=20.0)
    config = preset("bno055")
    s = simulate(truth, config, np.random.default_rng(21))
    t_meas = truth.t[s.truth_index]

    def dwell_mean(values, k):
        start = k * 23.0
        window = (t_meas > start + 1.0) & (t_meas < start + 19.0)
        return values[window].mean(axis=0)

    measured = [dwell_mean(s.mag, k) for k in range(3)]
    true = [dwell_mean(s.true_mag, k) for k in range(3)]
    true_change = np.linalg.norm(true[2] - true[0])
    assert true_change == pytest.approx(0.61, abs=0.02)
    # 18 s x 20 Hz = 360 updates of 0.5 µT noise per dwell: sd of a mean 0.026 µT per axis
    np.testing.assert_allclose(measured[2] - measured[0], true[2] - true[0], atol=0.15)
    np.testing.assert_allclose(measured[1] - measured[0], true[1] - true[0], atol=0.15)
    # without iron the same device sees no change beyond noise
    quiet = dataclasses.replace(config, magnetic=dataclasses.replace(config.magnetic, iron=()))
    q = simulate(truth, quiet, np.random.default_rng(21))
    change = np.linalg.norm(dwell_mean(q.mag, 2) - dwell_mean(q.mag, 0))
    assert change < 0.15 < true_change


def test_the_scene_field_is_the_configured_geomagnetic_field():
    """models/scene.xml's opt.magnetic (MuJoCo's own magnetometer) is the default
    MagneticEnvironmentConfig's field, rounded to 1 nT: the field has one source."""
    from sim.bno055.config import MagneticEnvironmentConfig
    from sim.bno055.magnetic import geomagnetic_field_enu
    from sim.participants import PARTICIPANTS
    from sim.world import build_model

    model = build_model(next(iter(PARTICIPANTS.values())))
    expected = geomagnetic_field_enu(MagneticEnvironmentConfig())
    np.testing.assert_allclose(model.opt.magnetic, expected, atol=0.5e-3)
