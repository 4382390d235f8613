"""Every command's ``--help`` answers without importing the heavy stack.

Each command of ``scenarios.cli.SUBCOMMANDS`` is run as ``python -m MODULE [prefix] --help`` in
a fresh subprocess, which then reports which of numba, MuJoCo, Matplotlib and SciPy it imported.
A module-presence check, not a timing test: those four are what made ``--help`` take 1.4-2.2 s
(numba alone about 0.4 s to import, SciPy's signal package about 0.6 s; ``docs/performance.md``).

A command that must import one of them before parsing goes into ``STILL_HEAVY`` with the chain
that does (a strict xfail: the mark must go when the chain is cut); none does today.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from scenarios.cli import ALIASES, SUBCOMMANDS

REPO = Path(__file__).resolve().parent.parent
HEAVY = ("numba", "mujoco", "matplotlib", "scipy")
PROBE = "HEAVY = " + repr(HEAVY) + """
import contextlib, io, json, runpy, sys
module, prefix = sys.argv[1], sys.argv[2:]
sys.argv = [module, *prefix, "--help"]
out = io.StringIO()
try:
    with contextlib.redirect_stdout(out):
        runpy.run_module(module, run_name="__main__", alter_sys=True)
except SystemExit as exc:
    code = exc.code
else:
    code = None
heavy = sorted({m.split(".")[0] for m in sys.modules} & set(HEAVY))
print(json.dumps({"code": code, "help": out.getvalue(), "heavy": heavy}))
"""

STILL_HEAVY: dict[str, str] = {}


def _commands() -> list:
    params = []
    for name, (module, prefix, _) in SUBCOMMANDS.items():
        if name in ALIASES:
            continue
        marks = ([pytest.mark.xfail(reason=STILL_HEAVY[name], strict=True)]
                 if name in STILL_HEAVY else [])
        params.append(pytest.param(module, prefix, id=name, marks=marks))
    return params


@pytest.mark.parametrize(("module", "prefix"), _commands())
def test_help_imports_no_heavy_module(module, prefix):
    result = subprocess.run([sys.executable, "-c", PROBE, module, *prefix], cwd=REPO,
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["code"] in (0, None), report
    assert "usage:" in report["help"]
    assert report["heavy"] == [], f"{module} --help imported {report['heavy']}"


def test_every_command_is_probed():
    """The list above is the CLI's: a new command is probed too, and no stale mark remains."""
    assert set(STILL_HEAVY) <= set(SUBCOMMANDS)
    assert ALIASES.keys() <= SUBCOMMANDS.keys()
