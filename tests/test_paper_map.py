"""docs/paper_map.md names only functions that exist (a renamed function fails here)."""

import importlib
import re
from pathlib import Path

PAPER_MAP = Path(__file__).resolve().parents[1] / "docs" / "paper_map.md"


def test_every_module_function_reference_resolves():
    text = PAPER_MAP.read_text()
    refs = sorted(set(re.findall(r"`(psm\.[a-z_]+):([A-Za-z_][A-Za-z_0-9.]*)", text)))
    assert len(refs) > 50
    missing = []
    for module, name in refs:
        obj = importlib.import_module(module)
        for part in name.split("."):
            if not hasattr(obj, part):
                missing.append(f"{module}:{name}")
                break
            obj = getattr(obj, part)
    assert not missing, f"docs/paper_map.md names missing functions: {missing}"
    for label in ("thepositionofbody", "thevelocityofbody", "MotionEquationGeneral",
                  "MatricesMotionforward", "filterbutterworth", "Theangularextertedforce",
                  "Theprobilitysafematrixara", "Thepredictedstepvariables",
                  "safestproblityargument", "Theprobilitysafematrixhorizen",
                  "Estimatedforcek", "Estimateedangularvelk", "Thedampingcoefficientsesti",
                  "TheDampingmatrixupdates", "Thetorqueestimateupdate",
                  "Safetyformulationcase", "thefrequencytransformfourier",
                  "Finallagrangianfunction", "LagrangianEquationmain"):
        assert label in text, f"equation {label} is not mapped"
