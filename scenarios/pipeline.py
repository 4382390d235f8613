"""The PSM of an existing recording, set up from the recording itself.

A whole trial (simulation -> recording -> PSM -> scores) is one ``scenarios.spec.TrialSpec`` run
by ``scenarios.spec.run_trial`` (docs/spec.md); every command goes through it, and scoring is
``scenarios.evaluation``. This module is the recording-level face of the PSM set-up, for a
recording whose spec is not at hand (a file, a real recording, the env's stream, a test)::

    rec = simulate_and_record(TrialKey("p1", "fast", 0, 0, True), sensor="bno055")
    psm = psm_for_recording(rec)          # the participant's m_b, l_b, r_b; the recording's rate
    out = psm.run(rec.frame)

:func:`psm_for_recording` is ``psm.factory.build_psm`` with the participant's own Table I body
parameters (``m_b`` kg, ``l_b`` m, ``r_b`` m from ``sim.participants``, stored in the recording's
metadata), the rate at which the recording's samples arrive (:func:`recording_rate_hz`: 100 Hz for
a streaming BNO055, 12 Hz for the paper's 10-15 Hz polled link; the same number as a spec's
resolved ``link`` rate), every other parameter at its default. ``tests/test_spec.py`` checks that
``run_trial``'s PSM output is this PSM's, bit for bit.
"""
from __future__ import annotations

from psm.config import PSMParams
from psm.factory import body_params, build_psm
from psm.io import nominal_rate_hz
from psm.model import PSM
from psm.orientation import OrientationConfig
from psm.probability_map import ProbabilityMap
from sim.bno055.config import config_from_dict
from sim.participants import Participant
from sim.recording import Recording, record
from sim.sensor_stream import link_rate_hz
from sim.trial import SimulationConfig, TrialKey, simulate_trial


def psm_params_for(participant: Participant | dict, base: PSMParams | None = None) -> PSMParams:
    """``base`` (default Table I) with the participant's own ``m_b`` (kg), ``l_b``, ``r_b`` (m).

    ``participant`` is a :class:`sim.participants.Participant` or its ``to_dict()`` (as stored in
    a recording's metadata).
    """
    return body_params(participant, base)


def recording_rate_hz(rec: Recording) -> float:
    """Hz, the rate at which ``rec``'s samples arrive: the nominal link rate of the sensor
    configuration in its metadata (``sim.sensor_stream.link_rate_hz``: the device rate of a
    streaming link, 1 / mean polling interval of a polled one), or, for a recording without one,
    1 / median interval of its timestamps (``psm.io.nominal_rate_hz``)."""
    sensor = rec.metadata.get("sensor")
    if sensor:
        return link_rate_hz(config_from_dict(sensor))
    return nominal_rate_hz(rec.frame["t"].to_numpy())


def psm_for_recording(rec: Recording, base: PSMParams | None = None,
                      pmap: ProbabilityMap | None = None,
                      orientation: OrientationConfig | None = None) -> PSM:
    """``psm.factory.build_psm`` for ``rec``: its participant's body (metadata ``participant``),
    its own rate (:func:`recording_rate_hz`), ``base`` for every other parameter (default
    Table I), ``pmap`` (None: the packaged map)."""
    return build_psm(rate_hz=recording_rate_hz(rec), body=rec.metadata["participant"],
                     params=base, pmap=pmap, orientation=orientation)


def simulate_and_record(key: TrialKey, sensor: str = "bno055",
                        config: SimulationConfig | None = None) -> Recording:
    """Simulate ``key`` and record it through the sensor preset ``sensor``."""
    return record(simulate_trial(key, config), sensor)
