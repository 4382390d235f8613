"""The PSM and the scores of an existing recording, set up from the recording itself.

A whole trial (simulation -> recording -> PSM -> scores) is one ``scenarios.spec.TrialSpec`` run
by ``scenarios.spec.run_trial`` (docs/spec.md); every command goes through it. This module is the
recording-level face of the same pieces, for a recording whose spec is not at hand (a file, a
real recording, a test)::

    rec = simulate_and_record(TrialKey("p1", "fast", 0, 0, True), sensor="bno055")
    psm = psm_for_recording(rec)          # the participant's m_b, l_b, r_b; the recording's rate
    scores = evaluate_recording(rec, pmap=None)                 # PSM + every baseline

Scoring is ``scenarios.evaluation`` (the one definition of success); nothing here re-implements it.
The PSM is set up by :func:`psm_for_recording`, the recording-level face of
``psm.factory.build_psm``: the participant's own Table I body parameters (``m_b`` kg, ``l_b`` m,
``r_b`` m from ``sim.participants``, stored in the recording's metadata), the rate at which the
recording's samples arrive (:func:`recording_rate_hz`: 100 Hz for a streaming BNO055, 12 Hz for the
paper's 10-15 Hz polled link; the same number as a spec's resolved ``link`` rate), every other
parameter at its default. ``tests/test_spec.py`` checks that ``run_trial`` and this path give the
same PSM output and scores bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from psm.config import PSMParams
from psm.factory import body_params, build_psm
from psm.io import nominal_rate_hz
from psm.model import PSM
from psm.orientation import OrientationConfig
from psm.probability_map import ProbabilityMap
from scenarios.baselines import BASELINES, BaselineConfig
from scenarios.evaluation import TrialScore, psm_flags, same_flags, score_trial
from scenarios.spec import PSM_DETECTOR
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


@dataclass(frozen=True)
class EvaluationConfig:
    """What is scored on each trial.

    Attributes:
        base_params: PSM parameters before the participant's body is filled in.
        baselines: names from ``scenarios.baselines.BASELINES`` scored beside the PSM.
        baseline: the baselines' shared settings.
    """

    base_params: PSMParams = field(default_factory=PSMParams)
    baselines: tuple[str, ...] = tuple(BASELINES)
    baseline: BaselineConfig = field(default_factory=BaselineConfig)

    def __post_init__(self) -> None:
        unknown = sorted(set(self.baselines) - set(BASELINES))
        if unknown:
            raise ValueError(f"baselines: unknown {unknown}; allowed: {', '.join(BASELINES)}")


def run_psm(rec: Recording, pmap: ProbabilityMap | None = None,
            config: EvaluationConfig | None = None) -> pd.DataFrame:
    """``PSM.run`` on ``rec`` with the PSM of :func:`psm_for_recording`."""
    cfg = config or EvaluationConfig()
    return psm_for_recording(rec, cfg.base_params, pmap).run(rec.frame)


def flags_of_detectors(rec: Recording, psm_frame: pd.DataFrame,
                       config: EvaluationConfig | None = None
                       ) -> tuple[dict[str, dict[str, np.ndarray]], np.ndarray]:
    """Per detector (the PSM, from its output ``psm_frame``, first; then each baseline) its
    per-constraint flags on ``rec``, and the scored mask (the PSM's error window filled) shared
    by all of them."""
    cfg = config or EvaluationConfig()
    flags, scored = psm_flags(psm_frame)
    detectors = {PSM_DETECTOR: flags}
    for name in cfg.baselines:
        detectors[name] = same_flags(BASELINES[name](rec.frame, cfg.baseline))
    return detectors, scored


def detector_flags(rec: Recording, pmap: ProbabilityMap | None = None,
                   config: EvaluationConfig | None = None
                   ) -> tuple[dict[str, dict[str, np.ndarray]], np.ndarray]:
    """:func:`flags_of_detectors` of a fresh :func:`run_psm` on ``rec``."""
    return flags_of_detectors(rec, run_psm(rec, pmap, config), config)


def score_detectors(rec: Recording, detectors: dict[str, dict[str, np.ndarray]],
                    scored: np.ndarray) -> list[TrialScore]:
    """Each detector's :class:`TrialScore` on ``rec`` (in the order of ``detectors``)."""
    return [score_trial(rec.frame, rec.metadata, flags, scored, detector=name)
            for name, flags in detectors.items()]


def evaluate_recording(rec: Recording, pmap: ProbabilityMap | None = None,
                       config: EvaluationConfig | None = None) -> list[TrialScore]:
    """The PSM's score (first) and each baseline's on ``rec``; ``pmap`` None: the default map."""
    return score_detectors(rec, *detector_flags(rec, pmap, config))
