"""When samples are measured (the device clock) and when the host receives them (the link)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import ClockConfig, LinkConfig
from .stages import draw_errors


@dataclass(frozen=True)
class DeviceTicks:
    """The device's accelerometer/gyroscope sample instants.

    Attributes:
        t: (K,) s, true time of each sample (truth time base).
        truth_index: (K,) int, nearest sample of the truth recording (where it is measured).
        mag_source: (K,) int, the tick whose magnetometer value the registers hold at tick k.
        rate_hz: the device's actual accelerometer/gyroscope rate, Hz (nominal times clock error).
    """

    t: np.ndarray
    truth_index: np.ndarray
    mag_source: np.ndarray
    rate_hz: float


def device_ticks(
    truth_t: np.ndarray, clock: ClockConfig, rng: np.random.Generator, *, population: str
) -> DeviceTicks:
    """Device sample instants over the span of ``truth_t`` (uniform, s).

    The device runs at ``imu_rate_hz * (1 + e)``, e drawn once per device (clock error), with a
    random power-on phase. The magnetometer updates on every ``imu_rate / mag_rate``-th tick (with
    a random phase) and the registers hold the last value in between. Each tick reads the truth at
    its nearest sample, so truth columns join exactly; the timing error is at most half a truth
    step (2.5 ms at 200 Hz, 1 ms at 500 Hz).
    """
    t0 = float(truth_t[0])
    dt_truth = float(truth_t[1] - truth_t[0])
    error = float(draw_errors(rng, clock.rate_error_sd, (1,), population=population)[0])
    rate = clock.imu_rate_hz * (1.0 + error)
    period = 1.0 / rate
    phase = rng.uniform(0.0, period)
    n = int(np.floor((float(truth_t[-1]) - t0 - phase) / period)) + 1
    t = t0 + phase + period * np.arange(max(n, 0))
    truth_index = np.clip(np.rint((t - t0) / dt_truth).astype(np.int64), 0, len(truth_t) - 1)
    ratio = round(clock.imu_rate_hz / clock.mag_rate_hz)
    mag_phase = int(rng.integers(ratio))
    k = np.arange(t.shape[0])
    mag_source = np.maximum(k - (k - mag_phase) % ratio, 0)
    return DeviceTicks(t=t, truth_index=truth_index, mag_source=mag_source, rate_hz=rate)


@dataclass(frozen=True)
class Delivery:
    """What the host receives.

    Attributes:
        tick: (M,) int, the device tick each received packet carries.
        t_receive: (M,) s, host receive time, strictly increasing.
        n_sent: number of packets the link tried to deliver (received + dropped).
    """

    tick: np.ndarray
    t_receive: np.ndarray
    n_sent: int


def gilbert_losses(
    rng: np.random.Generator, n: int, *, drop_rate: float, mean_burst_length: float
) -> np.ndarray:
    """(n,) bool, True where a packet is lost: a two-state Gilbert channel in its stationary
    regime, losing every packet in the bad state and none in the good one.

    Bad-state runs have mean length ``mean_burst_length`` (leave probability 1/L); the good
    state is left with probability drop_rate / (1 - drop_rate) / L, so the long-run loss fraction
    is ``drop_rate``.
    """
    if drop_rate == 0.0 or n == 0:
        return np.zeros(n, dtype=bool)
    leave_bad = 1.0 / mean_burst_length
    enter_bad = drop_rate / (1.0 - drop_rate) * leave_bad
    lost = np.empty(n, dtype=bool)
    state_bad = bool(rng.random() < drop_rate)
    i = 0
    while i < n:  # alternate geometric run lengths (memoryless, so the first run is too)
        run = int(rng.geometric(leave_bad if state_bad else enter_bad))
        lost[i : i + run] = state_bad
        i += run
        state_bad = not state_bad
    return lost


def deliver(
    tick_t: np.ndarray, link: LinkConfig, streams: dict[str, np.random.Generator]
) -> Delivery:
    """Packets from the device ticks (K,) s to the host.

    ``stream``: each tick is sent when measured. ``poll``: the module reads the latest tick at
    instants whose spacing is uniform in [1/poll_rate_max_hz, 1/poll_rate_min_hz]. Then drops
    (:func:`gilbert_losses`), then the receive time = send + latency + Exp(jitter), kept FIFO with
    at least ``min_spacing_s`` between receipts.

    Args:
        streams: generators for ``"link.poll"``, ``"link.drop"`` and ``"link.jitter"``.
    """
    if link.mode == "stream":
        tick = np.arange(tick_t.shape[0])
        send = np.asarray(tick_t, dtype=float)
    else:
        lo, hi = 1.0 / link.poll_rate_max_hz, 1.0 / link.poll_rate_min_hz
        span = float(tick_t[-1] - tick_t[0])
        n_max = int(np.ceil(span / lo)) + 2
        gaps = streams["link.poll"].uniform(lo, hi, size=n_max)
        polls = float(tick_t[0]) + np.cumsum(gaps)
        polls = polls[polls <= tick_t[-1]]
        tick = np.searchsorted(tick_t, polls, side="right") - 1
        send = polls
    n_sent = int(tick.shape[0])
    lost = gilbert_losses(
        streams["link.drop"],
        n_sent,
        drop_rate=link.drop_rate,
        mean_burst_length=link.mean_burst_length,
    )
    delay = np.full(n_sent, link.latency_s)
    if link.jitter_s > 0.0:
        delay = delay + streams["link.jitter"].exponential(link.jitter_s, size=n_sent)
    keep = ~lost
    tick, arrival = tick[keep], (send + delay)[keep]
    # FIFO with a minimum spacing: r[i] = max(arrival[i], r[i-1] + spacing).
    steps = link.min_spacing_s * np.arange(arrival.shape[0])
    t_receive = np.maximum.accumulate(arrival - steps) + steps
    return Delivery(tick=tick, t_receive=t_receive, n_sent=n_sent)
