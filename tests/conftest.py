"""Shared test set-up: offscreen rendering.

``mujoco`` picks its GL backend when it is first imported, which may be by any test module, so
``MUJOCO_GL`` is set here, before collection imports them (``egl`` works headless).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
