"""The simulated BNO055 one sample at a time, exactly: the batch sensor as per-packet affine maps.

``sim.bno055.simulate`` is a batch function of a whole :class:`~sim.truth.ImuTruth`. A closed-loop
user (the Gymnasium environment, ``sim.env``) needs each sample as soon as the host would receive
it, while the truth is still being simulated. This module gives exactly that, without
approximating the sensor model, by using two properties of ``simulate`` (read from its code):

1. **Everything random is independent of the signal values.** The device ticks, the per-device
   matrices and biases, drifts, random walks, white noise and the link (polls, drops, jitter) are
   drawn from the sensor's streams as functions of the time base only.
2. **Before the registers the chain is affine in the truth**, per delivered packet ``j``:

   * ``acc_j = A_j acc_true[i_j] + a_j``
   * ``gyr_j = G_j gyr_true[i_j] + S_j acc_true[i_j] + g_j`` (``S``: g-sensitivity)
   * ``mag_j = M_j m_site[h_j] + c_j`` with ``m_site = R_ws^T field_at(pos_w)`` the true field
     in the site frame at the held magnetometer instant ``h_j``,

   followed by saturation and quantisation (pointwise, applied here with the same
   ``sim.bno055.stages`` functions and limits).

:func:`affine_sensor` recovers ``A_j, G_j, S_j, M_j`` and the offsets by running ``simulate``
(registers off) on seven synthetic truths of the trial's time base, each from a fresh copy of the
same sensor generator: a zero truth, unit specific forces, unit rates and rotated fields. Then
:meth:`AffineSensor.sample` evaluates packet ``j`` from the live truth. The result equals
``simulate`` on the finished truth up to floating-point rounding of the reconstruction (about
1e-15 relative), which can move a value across a register LSB boundary only by that much: in
practice the streamed samples equal the batch recording bit for bit (``tests/test_env.py`` checks
it against ``sim.recording.record``).

Cost: seven batch simulations at reset (about 2-3 s for a 30 s trial), then O(1) per packet.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from psm.contract import DEG, STANDARD_GRAVITY
from sim.bno055 import SensorConfig, field_at, simulate, stages
from sim.bno055.device import STREAMS
from sim.bno055.timing import deliver, device_ticks
from sim.bno055.units import register_lsb
from sim.truth import ImuTruth


@dataclass(frozen=True)
class AffineSensor:
    """The sensor of one trial as affine maps per delivered packet (see the module docstring).

    Attributes:
        config: the sensor configuration.
        t_receive: (M,) s, host receive time of each packet.
        truth_index: (M,) index of the truth sample each packet measured (acc, gyr).
        mag_truth_index: (M,) index of the truth sample of the magnetometer value it holds.
        acc_matrix, gyr_matrix, gyr_acc_matrix, mag_matrix: (M, 3, 3).
        acc_offset, gyr_offset, mag_offset: (M, 3), in m/s², rad/s, µT.
    """

    config: SensorConfig
    t_receive: np.ndarray
    truth_index: np.ndarray
    mag_truth_index: np.ndarray
    acc_matrix: np.ndarray
    acc_offset: np.ndarray
    gyr_matrix: np.ndarray
    gyr_acc_matrix: np.ndarray
    gyr_offset: np.ndarray
    mag_matrix: np.ndarray
    mag_offset: np.ndarray

    def __len__(self) -> int:
        return int(self.t_receive.shape[0])

    def sample(self, j: int, acc_true: np.ndarray, gyr_true: np.ndarray,
               mag_site: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Packet ``j``: (acc m/s², gyr rad/s, mag µT), each (3,), from the truth at
        ``truth_index[j]`` (``acc_true`` m/s², ``gyr_true`` rad/s, site frame) and the true site-
        frame field ``mag_site`` (µT) at ``mag_truth_index[j]``."""
        row = self.sample_row(j, acc_true, gyr_true, mag_site)
        return row[0:3], row[3:6], row[6:9]

    def sample_row(self, j: int, acc_true: np.ndarray, gyr_true: np.ndarray,
                   mag_site: np.ndarray) -> np.ndarray:
        """Packet ``j`` as one (9,) row (acc m/s², gyr rad/s, mag µT; see :meth:`sample`): the
        register stage (saturation, quantisation; pointwise, ``sim.bno055.stages``) applied to
        the nine values at once with per-axis limits and LSBs, the same operation per value."""
        row = np.concatenate([
            self.acc_matrix[j] @ acc_true + self.acc_offset[j],
            self.gyr_matrix[j] @ gyr_true + self.gyr_acc_matrix[j] @ acc_true
            + self.gyr_offset[j],
            self.mag_matrix[j] @ mag_site + self.mag_offset[j]])
        limits, lsb = self._register_stage
        out = self.config.output
        if out.saturate:
            row = stages.saturate(row, limits)
        if out.quantise:
            row = stages.quantise(row, lsb)
        return row

    @functools.cached_property
    def _register_stage(self) -> tuple[np.ndarray, np.ndarray]:
        """(9,) saturation limits and (9,) LSBs per unit of the acc, gyr, mag values."""
        cfg = self.config
        lsb = register_lsb(cfg.output)
        mcfg = cfg.magnetometer
        limits = np.concatenate([np.full(3, cfg.accelerometer.range_g * STANDARD_GRAVITY),
                                 np.full(3, cfg.gyroscope.range_dps * DEG),
                                 [mcfg.range_xy_ut, mcfg.range_xy_ut, mcfg.range_z_ut]])
        return limits, np.repeat([lsb.acc, lsb.gyr, lsb.mag], 3).astype(float)


def link_rate_hz(config: SensorConfig) -> float:
    """Hz, the nominal rate at which the host receives samples: the device's output rate for a
    streaming link, the polling rate for a polled one (1 / mean polling interval when it varies
    uniformly in period: 12 Hz for the paper's 10-15 Hz). Drops and jitter are not counted."""
    link = config.link
    if link.mode == "stream":
        return float(config.clock.imu_rate_hz)
    return 2.0 / (1.0 / link.poll_rate_min_hz + 1.0 / link.poll_rate_max_hz)


def site_field(config: SensorConfig, quat_ws: np.ndarray, pos_w: np.ndarray) -> np.ndarray:
    """(N, 3) µT, the true field (geomagnetic + iron) in the site frame at (N, 4) orientations
    (w, x, y, z) and (N, 3) world positions, m."""
    rot = Rotation.from_quat(np.atleast_2d(quat_ws), scalar_first=True)
    return rot.inv().apply(field_at(config.magnetic, np.atleast_2d(pos_w)))


def affine_sensor(t: np.ndarray, config: SensorConfig,
                  rng_factory: Callable[[], np.random.Generator]) -> AffineSensor:
    """The per-packet affine maps of ``config`` on the uniform truth time base ``t`` (s).

    ``rng_factory()`` must return a fresh generator in the same state on every call (for a trial:
    ``lambda: sim.seeding.stream(seq, "sensor")``), the one ``sim.recording.record`` uses.
    """
    t = np.asarray(t, dtype=float)
    n = t.shape[0]
    raw = dataclasses.replace(config, output=dataclasses.replace(config.output, saturate=False,
                                                                 quantise=False))
    # The ticks and the deliveries, from the same named sub-streams simulate() spawns.
    streams = dict(zip(STREAMS, rng_factory().spawn(len(STREAMS)), strict=True))
    ticks = device_ticks(t, config.clock, streams["clock"], population=config.population)
    delivery = deliver(ticks.t, config.link, streams)
    truth_index = ticks.truth_index[delivery.tick]
    mag_truth_index = ticks.truth_index[ticks.mag_source[delivery.tick]]

    pos0 = np.array([0.0, 0.0, 1.0])
    quat_id = np.array([1.0, 0.0, 0.0, 0.0])
    turns = [Rotation.from_rotvec(0.5 * np.pi * np.eye(3)[k]).as_quat(scalar_first=True)
             for k in range(3)]

    def run(acc: np.ndarray, gyr: np.ndarray, quat: np.ndarray):
        truth = ImuTruth(t=t, quat_ws=np.tile(quat, (n, 1)), gyr=np.tile(gyr, (n, 1)),
                         acc=np.tile(acc, (n, 1)), pos_w=np.tile(pos0, (n, 1)))
        out = simulate(truth, raw, rng_factory())
        if not np.array_equal(out.truth_index, truth_index) \
                or not np.array_equal(out.t, delivery.t_receive):
            raise RuntimeError("sim.sensor_stream: the sensor's timing depends on more than its "
                               "time base; the affine decomposition does not apply")
        return out

    zero3 = np.zeros(3)
    base = run(zero3, zero3, quat_id)
    m = len(base)
    acc_matrix = np.empty((m, 3, 3))
    gyr_acc_matrix = np.empty((m, 3, 3))
    gyr_matrix = np.empty((m, 3, 3))
    mag_delta = np.empty((m, 3, 3))
    fields = np.empty((3, 3))
    f0 = site_field(config, quat_id, pos0)[0]
    for k in range(3):
        unit = np.eye(3)[k]
        acc_run = run(unit, zero3, turns[k])
        acc_matrix[:, :, k] = acc_run.acc - base.acc
        gyr_acc_matrix[:, :, k] = acc_run.gyr - base.gyr
        mag_delta[:, :, k] = acc_run.mag - base.mag
        fields[:, k] = site_field(config, turns[k], pos0)[0] - f0
        gyr_matrix[:, :, k] = run(zero3, unit, quat_id).gyr - base.gyr
    if np.linalg.cond(fields) > 1e6:
        raise RuntimeError("sim.sensor_stream: the probe fields are degenerate")
    mag_matrix = mag_delta @ np.linalg.inv(fields)
    return AffineSensor(
        config=config, t_receive=delivery.t_receive, truth_index=truth_index,
        mag_truth_index=mag_truth_index,
        acc_matrix=acc_matrix, acc_offset=base.acc,
        gyr_matrix=gyr_matrix, gyr_acc_matrix=gyr_acc_matrix, gyr_offset=base.gyr,
        mag_matrix=mag_matrix, mag_offset=base.mag - mag_matrix @ f0,
    )
