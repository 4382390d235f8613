"""scenarios.build_map: the packaged default map is the one the code builds, from map seeds only."""

import numpy as np

from psm.config import PSMParams
from psm.default_map import load_default_map
from scenarios.build_map import DEFAULT_PARTICIPANTS, REPETITIONS, build_map, map_keys
from scenarios.executors import ExecutorConfig
from scenarios.seeds import namespace_of


def test_map_trials_are_the_papers_repetitions_in_the_map_namespace():
    keys = map_keys(("p1", "p2"))
    assert REPETITIONS == {"slow": 2, "medium": 2, "fast": 1}
    assert len(keys) == 10 and not any(k.perturb for k in keys)
    assert {namespace_of(k.seed) for k in keys} == {"map"}
    assert len({(k.participant, k.speed, k.trial) for k in keys}) == 10


def test_packaged_default_map_is_reproduced_by_build_map():
    packaged = load_default_map()
    build = packaged.metadata["build"]
    assert tuple(build["participants"]) == DEFAULT_PARTICIPANTS
    assert build["sensor_preset"] == "bno055" and build["seed_namespace"] == "map"
    assert "package_version" in build
    assert packaged.metadata["sources"] == [k.name() for k in map_keys(DEFAULT_PARTICIPANTS)]
    rebuilt = build_map(DEFAULT_PARTICIPANTS, executor=ExecutorConfig(workers=2),
                        progress=False)
    # Fails when the simulation or the sensor changed since the map was built: rebuild it with
    # `python -m scenarios.build_map`.
    np.testing.assert_array_equal(rebuilt.counts, packaged.counts)
    np.testing.assert_array_equal(rebuilt.probability, packaged.probability)
    rebuilt.check_compatible(PSMParams())
    assert rebuilt.metadata["build"]["samples_per_trial"] == build["samples_per_trial"]
