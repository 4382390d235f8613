"""The MuJoCo world: the scene scaled to a participant, and a steppable simulation of one trial.

``build_model(participant)`` loads ``models/scene.xml`` into a ``mujoco.MjSpec``, scales the
humanoid to the participant (lengths by height, segment masses by de Leva fractions, the thorax to
``m_b``, the IMU to ``l_b`` above the lumbar joint, actuator gains with mass x length^2) and
compiles it. Nothing edits XML text.

:class:`World` steps one control interval (``control_dt``, 10 ms = one IMU sample) at a time::

    world = World(model, plan)            # plan: sim.motions.MotionPlan at the physics rate
    world.reset()
    while not world.done:
        world.step(disturbance)            # optional sim.world.Disturbance for this interval
    truth = world.truth()                  # sim.truth.ImuTruth at the physics rate

During an interval the actuators and the pelvis's mocap target follow ``plan`` sample by sample;
a :class:`Disturbance` (an external wrench on the thorax, held; a pelvis shift/rotation and
reference offsets, ramped linearly from the previous interval's) is the one way anything else
acts on the body: the perturbation hook (``sim.perturb``) and, later, an assistive controller
act only at step boundaries, and cause no step in the pelvis path.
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


def reference_site_quat(model: mujoco.MjModel, plan: MotionPlan, index: np.ndarray) -> np.ndarray:
    """(len(index), 4) orientation (w, x, y, z) of the IMU site that the plan asks for at samples
    ``index``: forward kinematics of the reference posture, i.e. perfect tracking."""
    data = mujoco.MjData(model)
    site = model.site(N.IMU_SITE).id
    root = int(model.joint(N.ROOT_JOINT).qposadr[0])
    qadr = np.array([model.jnt_qposadr[model.joint(j).id] for j in N.ACTUATED_JOINTS])
    out = np.zeros((len(index), 4))
    for row, i in enumerate(index):
        data.qpos[root:root + 3] = plan.pelvis_pos[i]
        data.qpos[root + 3:root + 7] = plan.pelvis_quat[i]
        data.qpos[qadr] = plan.ctrl[i]
        mujoco.mj_kinematics(model, data)
        mujoco.mju_mat2Quat(out[row], data.site_xmat[site])
    return out


@dataclass(frozen=True)
class Disturbance:
    """What acts on the humanoid, besides its script, during one control interval.

    Attributes:
        wrench_w: (6,) force (N) then torque (N m) on the thorax at its centre of mass, world
            frame; held over the interval (an assistive device or a push).
        pelvis_shift_w: (3,) m, displacement of the pelvis target from the plan.
        pelvis_rotvec_w: (3,) rad, rotation vector (world frame) applied to the pelvis target.
        ctrl_offset: (nu,) rad, added to the actuator references.
    The last three are reached at the end of the interval, ramped from the previous interval's.
    """

    wrench_w: np.ndarray
    pelvis_shift_w: np.ndarray
    pelvis_rotvec_w: np.ndarray
    ctrl_offset: np.ndarray

    @staticmethod
    def zero(nu: int = len(N.ACTUATED_JOINTS)) -> Disturbance:
        return Disturbance(np.zeros(6), np.zeros(3), np.zeros(3), np.zeros(nu))


NO_DISTURBANCE = Disturbance.zero()


def rotvec_to_quat(rotvec: np.ndarray) -> np.ndarray:
    """(n, 4) unit quaternions (w, x, y, z) of rotation vectors ``rotvec`` (n, 3), rad."""
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    half = 0.5 * angle
    scale = np.where(angle > 1e-12, np.sin(half) / np.maximum(angle, 1e-300), 0.5)
    return np.concatenate([np.cos(half), rotvec * scale], axis=-1)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of (n, 4) quaternions (w, x, y, z)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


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
        self._disturbance = NO_DISTURBANCE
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

    def step(self, disturbance: Disturbance | None = None) -> None:
        """Advance one control interval under ``disturbance`` (``None``: none).

        The wrench is held over the interval; the pelvis shift and rotation and the reference
        offsets are ramped linearly from the previous interval's values to these.
        """
        if self.done:
            raise RuntimeError("World.step called after the plan ended; call reset()")
        m, d, p = self.model, self.data, self.plan
        new = NO_DISTURBANCE if disturbance is None else disturbance
        prev = self._disturbance
        d.xfrc_applied[self._thorax] = new.wrench_w
        i0 = self.interval * self.substeps
        i1 = i0 + self.substeps
        ctrl, pos, quat = p.ctrl[i0:i1], p.pelvis_pos[i0:i1], p.pelvis_quat[i0:i1]
        if prev is not NO_DISTURBANCE or new is not NO_DISTURBANCE:
            r = self._ramp[:, None]
            pos = pos + prev.pelvis_shift_w + r * (new.pelvis_shift_w - prev.pelvis_shift_w)
            rotvec = prev.pelvis_rotvec_w + r * (new.pelvis_rotvec_w - prev.pelvis_rotvec_w)
            quat = quat_multiply(rotvec_to_quat(rotvec), quat)
            ctrl = ctrl + prev.ctrl_offset + r * (new.ctrl_offset - prev.ctrl_offset)
        k = self._mocap
        for j in range(self.substeps):
            d.ctrl[:] = ctrl[j]
            d.mocap_pos[k] = pos[j]
            d.mocap_quat[k] = quat[j]
            mujoco.mj_step(m, d)
            self._sensordata[i0 + j] = d.sensordata
        self._disturbance = new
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

    def truth_rows(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray]:
        """(quat_ws, gyr rad/s, acc m/s², pos_w m) of the truth samples ``index`` simulated so far,
        without copying the rest (for streaming consumers such as ``sim.sensor_stream``)."""
        index = np.asarray(index, dtype=np.int64)
        n = self.interval * self.substeps
        if index.size and (index.min() < 0 or index.max() >= n):
            raise IndexError(f"truth sample index out of the {n} samples simulated so far")
        sd, s = self._sensordata[index], self._sensors
        return sd[..., s.quat], sd[..., s.gyr], sd[..., s.acc], sd[..., s.pos]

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
