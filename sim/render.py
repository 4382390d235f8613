"""Offscreen rendering of a simulated trial (``MUJOCO_GL=egl`` works headless).

A chase camera looks at the pelvis from the person's front-left, walls hidden (geom group 3), so
that postures read clearly in every room.
"""

from __future__ import annotations

import mujoco
import numpy as np

from sim import names as N

WALL_GROUP = 3


class TrialRenderer:
    """Renders generalised positions of one model to RGB frames (uint8, H x W x 3)."""

    def __init__(self, model: mujoco.MjModel, *, width: int = 480, height: int = 360) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[WALL_GROUP] = 0
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = 2.8
        self.camera.elevation = -18.0
        self._pelvis = model.body(N.PELVIS).id

    def frame(self, qpos: np.ndarray) -> np.ndarray:
        """One frame of the state ``qpos`` (nq,)."""
        d = self.data
        d.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, d)
        pelvis = d.xpos[self._pelvis]
        heading = d.xmat[self._pelvis].reshape(3, 3)[:, 0]
        # Look from 60 deg left of the person's facing direction, at chest height.
        azimuth = np.degrees(np.arctan2(heading[1], heading[0])) + 60.0 + 180.0
        self.camera.lookat[:] = (pelvis[0], pelvis[1], max(pelvis[2], 0.5) + 0.1)
        self.camera.azimuth = azimuth
        self.renderer.update_scene(d, self.camera, self.option)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()
