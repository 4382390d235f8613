"""The MuJoCo world: the scene scaled to a participant, and a steppable simulation of one trial.

``build_model(participant)`` loads ``models/scene.xml`` into a ``mujoco.MjSpec``, scales the
humanoid to the participant (lengths by height, segment masses by de Leva fractions, the thorax to
``m_b``, the IMU to ``l_b`` above the lumbar joint, actuator gains with mass x length^2) and
compiles it. Nothing edits XML text.

:class:`World` steps one control interval (``control_dt``, 10 ms = one IMU sample) at a time::

    world = World(model, plan)            # plan: sim.motions.MotionPlan at the physics rate
    world.reset()
    while not world.done:
        world.step(wrench_w=..., pelvis_offset_w=...)   # optional disturbances, held this interval
    truth = world.truth()                  # sim.truth.ImuTruth at the physics rate

During an interval the actuators and the pelvis's mocap target follow ``plan`` sample by sample;
the external wrench (N, N m; world frame, at the thorax's centre of mass) is held, and the pelvis
offset (m) is ramped linearly from the previous interval's value, so that a perturbation hook or
an assistive controller acting only at step boundaries causes no step in the pelvis path.
Truth is recorded at every physics step: sample ``i`` is the state at ``t = i * timestep``
(MuJoCo evaluates sensors at the start of ``mj_step``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import mujoco
import numpy as np

from models import MODEL_DIR
from sim import names as N
from sim.motions import MotionPlan
from sim.participants import REFERENCE_HEIGHT_M, Participant
from sim.truth import ImuTruth

CONTROL_DT_S: float = 0.01
"""One control interval = one IMU sample of the BNO055 at 100 Hz, s."""

SETTLE_S: float = 1.0
"""Unrecorded time for which ``World.reset`` holds the first posture so the trial starts at rest, s."""

_REFERENCE_MASS_KG = 62.0  # the mass models/humanoid.xml's gains are tuned for


def _humanoid_bodies(spec: mujoco.MjSpec) -> list:
    root = spec.body(N.PELVIS)
    return [root, *root.find_all(mujoco.mjtObj.mjOBJ_BODY)]


def build_spec(participant: Participant) -> mujoco.MjSpec:
    """The scene's ``MjSpec`` with the humanoid scaled to ``participant`` (not yet compiled)."""
    spec = mujoco.MjSpec.from_file(str(MODEL_DIR / N.SCENE_FILE))
    s = participant.height_m / REFERENCE_HEIGHT_M
    gain = (participant.mass_kg / _REFERENCE_MASS_KG) * s * s
    segment_of = {b: seg for seg, bodies in N.SEGMENT_BODIES.items() for b in bodies}
    for body in [*_humanoid_bodies(spec), spec.body(N.PELVIS_TARGET)]:
        body.pos = np.asarray(body.pos) * s
        geoms = list(body.geoms)
        for g in geoms:
            g.pos = np.asarray(g.pos) * s
            g.size = np.asarray(g.size) * s
            if not np.isnan(g.fromto[0]):
                g.fromto = np.asarray(g.fromto) * s
        for site in body.sites:
            site.pos = np.asarray(site.pos) * s
            site.size = np.asarray(site.size) * s
        if body.name in segment_of:
            ref = sum(g.mass for g in geoms)
            target = participant.segment_mass_kg(segment_of[body.name])
            for g in geoms:
                g.mass = g.mass * target / ref
        for j in body.joints:
            j.damping = j.damping * gain
            j.armature = j.armature * gain
    imu = spec.site(N.IMU_SITE)
    imu.pos = np.array([imu.pos[0], imu.pos[1], participant.l_b])
    for act in spec.actuators:
        act.gainprm[0] *= gain
        act.biasprm[1] *= gain
        act.biasprm[2] *= gain
    return spec


def build_model(participant: Participant) -> mujoco.MjModel:
    """The compiled scene for ``participant``."""
    return build_spec(participant).compile()


def model_hash(participant: Participant) -> str:
    """SHA-256 (hex) of the participant's scaled MJCF, as MuJoCo writes it back out."""
    spec = build_spec(participant)
    spec.compile()
    return hashlib.sha256(spec.to_xml().encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class SensorLayout:
    """Where each IMU signal sits in ``MjData.sensordata``."""

    quat: slice
    gyr: slice
    acc: slice
    mag: slice
    pos: slice

    @staticmethod
    def of(model: mujoco.MjModel) -> SensorLayout:
        def sl(name: str) -> slice:
            sensor = model.sensor(name)
            return slice(int(sensor.adr[0]), int(sensor.adr[0] + sensor.dim[0]))

        return SensorLayout(sl(N.SENSOR_QUAT), sl(N.SENSOR_GYRO), sl(N.SENSOR_ACC),
                            sl(N.SENSOR_MAG), sl(N.SENSOR_POS))


class World:
    """One trial's simulation, stepped one control interval at a time (see the module docstring).

    Args:
        model: from :func:`build_model`.
        plan: the trial's references at the model's timestep.
        control_dt: control interval, s (a whole number of physics steps).
    """

    def __init__(self, model: mujoco.MjModel, plan: MotionPlan, *,
                 control_dt: float = CONTROL_DT_S) -> None:
        dt = model.opt.timestep
        substeps = round(control_dt / dt)
        if substeps < 1 or abs(substeps * dt - control_dt) > 1e-12:
            raise ValueError(f"control_dt must be a multiple of the timestep {dt} s; "
                             f"got {control_dt}")
        if not np.allclose(np.diff(plan.t[:2]), dt):
            raise ValueError(f"plan must be sampled at the model timestep {dt} s")
        self.model = model
        self.data = mujoco.MjData(model)
        self.plan = plan
        self.substeps = substeps
        self.control_dt = control_dt
        self.n_intervals = (plan.t.shape[0] - 1) // substeps
        self._sensors = SensorLayout.of(model)
        self._thorax = model.body(N.THORAX).id
        self._mocap = int(model.body_mocapid[model.body(N.PELVIS_TARGET).id])
        self._qadr = np.array([model.jnt_qposadr[model.joint(j).id] for j in N.ACTUATED_JOINTS])
        root = model.joint(N.ROOT_JOINT)
        self._root_qadr = int(root.qposadr[0])
        surfaces = [model.geom(g).id for g in N.SUPPORT_SURFACES]
        self._surface_of_geom = np.full(model.ngeom, -1)
        self._surface_of_geom[surfaces] = np.arange(len(surfaces))
        self._ramp = np.arange(substeps) / substeps
        self._zero3 = np.zeros(3)
        n = self.n_intervals * substeps
        self._sensordata = np.zeros((n, model.nsensordata))
        self._qpos = np.zeros((self.n_intervals + 1, model.nq))
        self.reset()

    # -- state -----------------------------------------------------------------------------

    def reset(self) -> None:
        """Back to t = 0 with the humanoid in the plan's first posture, at rest."""
        m, d, p = self.model, self.data, self.plan
        mujoco.mj_resetData(m, d)
        a = self._root_qadr
        d.qpos[a:a + 3] = p.pelvis_pos[0]
        d.qpos[a + 3:a + 7] = p.pelvis_quat[0]
        d.qpos[self._qadr] = p.ctrl[0]
        d.ctrl[:] = p.ctrl[0]
        d.mocap_pos[self._mocap] = p.pelvis_pos[0]
        d.mocap_quat[self._mocap] = p.pelvis_quat[0]
        # Settle into the first posture (unrecorded), so that the trial starts at rest.
        for _ in range(round(SETTLE_S / m.opt.timestep)):
            mujoco.mj_step(m, d)
        d.time = 0.0
        mujoco.mj_forward(m, d)
        self.interval = 0
        self._offset = np.zeros(3)
        self.max_penetration_m = np.zeros(len(N.SUPPORT_SURFACES))
        self._sensordata[:] = 0.0
        self._qpos[0] = d.qpos

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self.interval * self.control_dt

    @property
    def done(self) -> bool:
        return self.interval >= self.n_intervals

    # -- stepping --------------------------------------------------------------------------

    def step(self, *, wrench_w: np.ndarray | None = None,
             pelvis_offset_w: np.ndarray | None = None) -> None:
        """Advance one control interval.

        Args:
            wrench_w: (6,) force (N) then torque (N m), world frame, on the thorax at its centre
                of mass, held over the interval; ``None`` for none.
            pelvis_offset_w: (3,) m, displacement of the pelvis target from the plan reached at
                the end of the interval (ramped from the previous one); ``None`` for zero.
        """
        if self.done:
            raise RuntimeError("World.step called after the plan ended; call reset()")
        m, d, p = self.model, self.data, self.plan
        d.xfrc_applied[self._thorax] = 0.0 if wrench_w is None else wrench_w
        target = self._zero3 if pelvis_offset_w is None else np.asarray(pelvis_offset_w, float)
        i0 = self.interval * self.substeps
        i1 = i0 + self.substeps
        pos = p.pelvis_pos[i0:i1] + self._offset + np.outer(self._ramp, target - self._offset)
        ctrl, quat, k = p.ctrl, p.pelvis_quat, self._mocap
        for j, i in enumerate(range(i0, i1)):
            d.ctrl[:] = ctrl[i]
            d.mocap_pos[k] = pos[j]
            d.mocap_quat[k] = quat[i]
            mujoco.mj_step(m, d)
            self._sensordata[i] = d.sensordata
        self._offset = target
        self.interval += 1
        self._qpos[self.interval] = d.qpos
        self._track_penetration()

    def _track_penetration(self) -> None:
        n = self.data.ncon
        if n == 0:
            return
        contact = self.data.contact
        surface = self._surface_of_geom[contact.geom[:n]].max(axis=1)
        depth = -contact.dist[:n]
        hit = surface >= 0
        np.maximum.at(self.max_penetration_m, surface[hit], depth[hit])

    # -- read-out --------------------------------------------------------------------------

    def truth(self) -> ImuTruth:
        """The IMU site's truth for the samples simulated so far (physics rate)."""
        n = self.interval * self.substeps
        sd, s = self._sensordata[:n], self._sensors
        return ImuTruth(
            t=np.arange(n) * self.model.opt.timestep,
            quat_ws=sd[:, s.quat].copy(),
            gyr=sd[:, s.gyr].copy(),
            acc=sd[:, s.acc].copy(),
            pos_w=sd[:, s.pos].copy(),
        )

    def qpos(self) -> np.ndarray:
        """(intervals + 1, nq) generalised positions at the control-interval boundaries (for
        rendering): row ``k`` is the state at ``t = k * control_dt``."""
        return self._qpos[: self.interval + 1].copy()

    def magnetic_field_s(self) -> np.ndarray:
        """(n, 3) µT, the uniform field ``opt.magnetic`` in the sensor frame (MuJoCo's
        magnetometer), for the samples simulated so far."""
        n = self.interval * self.substeps
        return self._sensordata[:n, self._sensors.mag].copy()

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far, by name (empty when there were none)."""
        return {
            mujoco.mjtWarning(i).name: int(w.number)
            for i, w in enumerate(self.data.warning)
            if w.number
        }
