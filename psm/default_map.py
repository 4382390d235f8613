"""The packaged default probability map and its builder.

**Interim provenance.** The proper default map is meant to come from simulated unperturbed trials
of two participants (paper Section IV), which the simulator will produce. Until then the packaged
``psm/data/default_map.npz`` is built from real *safe* recordings: the SisFall activity (ADL,
``D*``) files of subject SA01, trial R01 (walking, sitting down and standing up, lying down and
sitting up, bending, a stumble while walking). Caveats, also stored in the file's metadata: the
SisFall sensor sits at the **waist**, not the chest, so trunk flexion shows as less tilt; it is
one young adult, not the paper's two participants at five speeds; it has no magnetometer; D18
(stumble) is an ADL in SisFall although a stumble is arguably not safe motion.

Regenerate with ``python -m psm build-map --sisfall-dir DIR --out psm/data/default_map.npz``.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

import numpy as np

from .config import PSMParams
from .io import SISFALL_RATE_HZ, load_sisfall
from .orientation import OrientationConfig
from .probability_map import ProbabilityMap, build_probability_map, load_map

DEFAULT_MAP_NAME = "default_map.npz"
PROVENANCE = (
    "INTERIM default map: built from real safe recordings, the SisFall ADL (D*) files of subject "
    "SA01 trial R01 (Sucerquia et al., Sensors 17(1):198, 2017), 200 Hz, 6-axis VQF orientation "
    "(no magnetometer). The SisFall sensor is worn at the WAIST, not the chest as in the paper; "
    "one subject, not the paper's two participants at five speeds. To be replaced by a map from "
    "simulated unperturbed trials."
)


def shared_dir() -> Path | None:
    """``shared/`` beside the repository (or ``$PSM_SHARED_DIR``, or /work/shared), if present."""
    env = os.environ.get("PSM_SHARED_DIR")
    candidates = [Path(env)] if env else []
    repo = Path(__file__).resolve().parents[1]
    candidates += [repo.parent / "shared", Path("/work/shared")]
    for cand in candidates:
        if (cand / "data" / "sisfall").is_dir():
            return cand
    return None


def sisfall_files(directory: str | os.PathLike, *, prefix: str) -> list[Path]:
    """Sorted SisFall files in ``directory`` whose activity code starts with ``prefix``."""
    return sorted(Path(directory).glob(f"{prefix}*_*.txt"))


def build_map_from_sisfall(files: list[Path], *, params: PSMParams | None = None,
                           provenance: str = PROVENANCE) -> ProbabilityMap:
    """Map from SisFall recordings (all samples pooled), 6-axis orientation."""
    from .model import reduced_variables

    params = params or PSMParams()
    if not files:
        raise ValueError("no SisFall files given to build a map from")
    thetas, omegas = [], []
    for path in files:
        tg, w = reduced_variables(load_sisfall(path), rate_hz=SISFALL_RATE_HZ, params=params,
                                  orientation=OrientationConfig(use_magnetometer=False))
        thetas.append(tg)
        omegas.append(w)
    return build_probability_map(np.concatenate(thetas), np.concatenate(omegas), params=params,
                                 sources=[p.name for p in files], provenance=provenance)


def default_map_path() -> Path:
    """Path of the packaged default map file."""
    return Path(str(resources.files("psm") / "data" / DEFAULT_MAP_NAME))


def load_default_map() -> ProbabilityMap:
    """The packaged default map (see module docstring for its provenance)."""
    return load_map(default_map_path())
