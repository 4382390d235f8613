"""Probability map: build by hand, save/load round trip, bad files, compatibility, figure."""

import json
import zipfile

import numpy as np
import pytest

from psm.config import PSMParams
from psm.probability_map import (
    FORMAT_VERSION,
    MapFileError,
    build_probability_map,
    load_map,
    plot_probability_map,
    save_map,
)


def _small_map(params=None):
    params = params or PSMParams()
    # θ_g = 0 → node round(12.836) = 13; ω = 0.4 → round(5.28) = 5; ω = 3.0 > ω_max → column 33
    tg = np.array([0.0, 0.0, 0.0, 1.0])
    w = np.array([0.4, 0.4, 3.0, 0.0])
    return build_probability_map(tg, w, params=params, sources=["a", "b"], provenance="test")


def test_build_counts_nearest_nodes_and_normalises_to_one():
    pmap = _small_map()
    assert pmap.probability.shape == (34, 34)
    assert pmap.counts[13, 5] == 2 and pmap.counts[13, 33] == 1
    assert pmap.counts[round((1.0 + 1.0) * 33 / (np.pi / 2 + 1)), 0] == 1
    assert pmap.probability.sum() == pytest.approx(1.0)
    assert pmap.probability[13, 5] == pytest.approx(0.5)


def test_zero_overflow_drops_fast_samples_and_max_normalisation():
    pmap = _small_map(PSMParams(omega_overflow="zero", map_normalisation="max"))
    assert pmap.counts.sum() == 3 and pmap.counts[13, 33] == 0
    assert pmap.probability.max() == 1.0
    assert pmap.single_sample_probability == pytest.approx(0.5)


def test_save_load_round_trip(tmp_path):
    pmap = _small_map()
    path = save_map(pmap, tmp_path / "m.npz")
    back = load_map(path)
    np.testing.assert_array_equal(back.probability, pmap.probability)
    np.testing.assert_array_equal(back.counts, pmap.counts)
    assert back.metadata == pmap.metadata
    assert back.metadata["sources"] == ["a", "b"]
    assert back.theta_g_max == pmap.theta_g_max and back.n_theta == 33
    assert not list(tmp_path.glob("*.tmp*"))  # atomic write leaves nothing behind


def test_missing_corrupt_and_wrong_version_files(tmp_path):
    with pytest.raises(MapFileError, match="does not exist"):
        load_map(tmp_path / "none.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"this is not a zip file")
    with pytest.raises(MapFileError, match="corrupt"):
        load_map(bad)
    pmap = _small_map()
    path = save_map(pmap, tmp_path / "m.npz")
    # truncated file
    trunc = tmp_path / "trunc.npz"
    trunc.write_bytes(path.read_bytes()[:200])
    with pytest.raises(MapFileError, match="corrupt"):
        load_map(trunc)
    # wrong version
    meta = dict(pmap.metadata, format_version=FORMAT_VERSION + 1)
    old = tmp_path / "old.npz"
    np.savez(old, probability=pmap.probability, counts=pmap.counts,
             metadata=np.array(json.dumps(meta)))
    with pytest.raises(MapFileError, match="format_version"):
        load_map(old)
    # missing array
    lack = tmp_path / "lack.npz"
    np.savez(lack, probability=pmap.probability, metadata=np.array(json.dumps(pmap.metadata)))
    with pytest.raises(MapFileError, match="counts"):
        load_map(lack)
    # a pickled object array is refused, not executed
    pick = tmp_path / "pick.npz"
    np.savez(pick, probability=pmap.probability, counts=pmap.counts,
             metadata=np.array([{"x": 1}], dtype=object))
    with pytest.raises(MapFileError):
        load_map(pick)
    assert zipfile.is_zipfile(path)


def test_compatibility_check_names_the_mismatch():
    pmap = _small_map()
    pmap.check_compatible(PSMParams())
    with pytest.raises(MapFileError, match="n_theta"):
        pmap.check_compatible(PSMParams(bin_rule="absolute_width"))
    with pytest.raises(MapFileError, match="omega_source"):
        pmap.check_compatible(PSMParams(omega_source="euler_rates"))


def test_bad_samples_are_rejected():
    with pytest.raises(ValueError, match="zero samples"):
        build_probability_map(np.array([]), np.array([]), params=PSMParams(), sources=[],
                              provenance="")
    with pytest.raises(ValueError, match="finite"):
        build_probability_map(np.array([np.nan]), np.array([0.0]), params=PSMParams(),
                              sources=[], provenance="")


def test_heat_map_figure():
    import matplotlib

    matplotlib.use("Agg")
    fig = plot_probability_map(_small_map())
    ax = fig.axes[0]
    assert ax.get_xlabel().startswith("ω") and ax.get_ylabel().startswith("θ_g")
    assert len(ax.images) == 1


def test_packaged_default_map_loads_and_states_its_provenance():
    from psm.default_map import load_default_map

    pmap = load_default_map()
    pmap.check_compatible(PSMParams())
    # built by scenarios.build_map from simulated unperturbed trials (map seed namespace)
    assert "scenarios.build_map" in pmap.metadata["provenance"]
    assert pmap.metadata["build"]["seed_namespace"] == "map"
    assert all(s.endswith("-clean") for s in pmap.metadata["sources"])


def test_map_from_recording_frames_pools_their_reduced_variables():
    """The public builder (used by scenarios.build_map) equals reduced_variables +
    build_probability_map on the pooled samples, ignores extra columns, and a PSM with custom
    body parameters accepts the map."""
    from psm import PSM, build_map_from_recordings, reduced_variables
    from psm.synthetic_recordings import static_recording, sway_recording

    params = PSMParams(m_b=30.0, l_b=0.25)
    frames = [sway_recording(seconds=3.0, rate_hz=50.0, rng=np.random.default_rng(1)),
              static_recording(seconds=2.0, rate_hz=50.0, pitch=0.4)]
    frames[0]["label"] = "safe"
    pmap = build_map_from_recordings(frames, params=params, sources=["sway", "still"],
                                     provenance="test")
    pooled = [reduced_variables(f, rate_hz=50.0, params=params) for f in frames]
    by_hand = build_probability_map(np.concatenate([p[0] for p in pooled]),
                                    np.concatenate([p[1] for p in pooled]), params=params,
                                    sources=["sway", "still"], provenance="test")
    np.testing.assert_array_equal(pmap.counts, by_hand.counts)
    assert pmap.metadata["n_samples"] == 250 and pmap.metadata["sources"] == ["sway", "still"]
    # the still recording (θ_g = 0.4 rad, ω = 0) fills node round((0.4 + 1) 33 / 2.5708) = 18, 0
    assert pmap.counts[18, 0] >= 90
    out = PSM(rate_hz=50.0, params=params, pmap=pmap).run(frames[1])
    assert (out["level_theta"] == "high").all()
    with pytest.raises(ValueError, match="sources"):
        build_map_from_recordings(frames, params=params, sources=["one"])
    with pytest.raises(ValueError, match="no recordings"):
        build_map_from_recordings([], params=params)
