"""Shared test set-up: offscreen rendering.

``mujoco`` picks its GL backend when it is first imported, which may be by any test module, so
``MUJOCO_GL`` is set here, before collection imports them (``egl`` works headless).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
# scenarios.run compiles the PSM kernel ahead in a child process (psm.compile_ahead); the suite's
# cache is warm after the first test, so each child would only import and exit. Off here;
# tests/test_compile_ahead.py turns it on where it tests it.
os.environ.setdefault("PSM_TESTBED_NO_COMPILE_AHEAD", "1")

# Property-based tests (hypothesis): a bounded example count in the normal suite, a long run on
# request: PSM_TESTBED_HYPOTHESIS_PROFILE=long python -m pytest tests/test_fuzz.py
try:
    from hypothesis import HealthCheck, settings

    settings.register_profile("default", max_examples=40, deadline=None, derandomize=True,
                              database=None, suppress_health_check=[HealthCheck.too_slow])
    settings.register_profile("long", max_examples=2000, deadline=None,
                              suppress_health_check=[HealthCheck.too_slow])
    settings.load_profile(os.environ.get("PSM_TESTBED_HYPOTHESIS_PROFILE", "default"))
except ImportError:  # hypothesis is in the dev extra; its tests skip without it
    pass
