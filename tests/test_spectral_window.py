"""The spectral window's incremental form (``psm.levels``, "The incremental form": products and
partial sums kept per window position, recomputed from the position written) gives the band means
of the definition, ``spectral_means`` over the whole window, bit for bit: on its own, over any
sequence of writes, and inside the kernel, over a recording with a gap."""

from __future__ import annotations

import numpy as np
import pytest

from psm import PSM, PSMParams
from psm.levels import (
    dft_basis,
    spectral_means,
    spectral_means_of_sums,
    spectral_partial_sums,
    spectral_terms_row,
)
from psm.synthetic_recordings import sway_recording

RATE_HZ = 100.0


def _bits(x: float) -> int:
    return int(np.float64(x).view(np.uint64))


def _awkward_values(rng: np.random.Generator, n: int) -> np.ndarray:
    """Errors with the values where a different order or form of the operations would show:
    ±0.0, a subnormal, large and tiny magnitudes, repeated values, ±inf (the kernel's errors
    are finite; no NaN, whose sign and payload neither IEEE 754 nor LLVM fixes)."""
    values = rng.normal(0.0, 0.05, n)
    special = np.array([0.0, -0.0, 5e-324, 1e-300, 1e6, 3.0, 3.0, -0.0, np.inf, -np.inf])
    picks = rng.random(n) < 0.1
    values[picks] = rng.choice(special, int(picks.sum()))
    return values


@pytest.mark.parametrize("window,with_dc", [(32, False), (32, True), (15, False), (8, True)])
def test_incremental_sums_give_the_definitions_bits(window, with_dc):
    rng = np.random.default_rng(window)
    basis, weight = dft_basis(window, with_dc=with_dc)
    n_bins = weight.shape[0]
    ring = np.zeros((2, window))
    terms = np.full(4 * n_bins * window, np.nan)  # never read before written
    sums = np.full(4 * n_bins * window, np.nan)
    e_theta, e_omega = _awkward_values(rng, 400), _awkward_values(rng, 400)
    index = 0
    for k in range(400):
        if k in (0, 123, 124, 300):  # a reset fills the window with the sample's value
            ring[0], ring[1] = e_theta[k], e_omega[k]
            for n in range(window):
                spectral_terms_row(terms, n, e_theta[k], e_omega[k], basis)
            first, index = 0, 0
        else:
            ring[0, index], ring[1, index] = e_theta[k], e_omega[k]
            spectral_terms_row(terms, index, e_theta[k], e_omega[k], basis)
            first, index = index, (index + 1) % window
        spectral_partial_sums(sums, terms, first, window, n_bins)
        ours = spectral_means_of_sums(sums, window, weight)
        definition = spectral_means(ring, basis, weight)
        assert [_bits(v) for v in ours] == [_bits(v) for v in definition], k


def _window_replayed(out, window: int) -> list[tuple[float, float]]:
    """The definition's band means of every row of a PSM output, from its e_θ, e_ω columns and
    its reset rows (the first, and every row after a gap), as the kernel fills the window."""
    ring = np.zeros((2, window))
    index = 0
    means = []
    params = PSMParams(spectral_window=window)
    basis, weight = dft_basis(window, with_dc=params.spectral_band == "with_dc")
    for k, (e_theta, e_omega, gap) in enumerate(
            zip(out["e_theta"], out["e_omega"], out["gap"], strict=True)):
        if k == 0 or gap:
            ring[0], ring[1], index = e_theta, e_omega, 0
        else:
            ring[0, index], ring[1, index] = e_theta, e_omega
            index = (index + 1) % window
        means.append(spectral_means(ring, basis, weight))
    return means


@pytest.mark.parametrize("window", [32, 9])
def test_kernel_band_means_are_the_definitions_over_its_window(window):
    recording = sway_recording(seconds=12.0, rate_hz=RATE_HZ, rng=np.random.default_rng(4))
    recording = recording.drop(index=range(500, 560)).reset_index(drop=True)  # a 0.61 s gap
    out = PSM(rate_hz=RATE_HZ, params=PSMParams(spectral_window=window)).run(recording)
    assert out["gap"].sum() == 1
    replayed = _window_replayed(out, window)
    assert [(_bits(a), _bits(b)) for a, b in replayed] == \
        [(_bits(a), _bits(b)) for a, b in zip(out["E_theta"], out["E_omega"], strict=True)]
