"""Counters of what a channel did, and their summaries.

A :class:`Channel <lagless.link.channel.Channel>` updates its :class:`ChannelStats` in
place on every packet, with plain Python integers and lists (no NumPy per packet); the
arrays and summaries are computed only when asked for.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from lagless.errors import ConfigError

__all__ = ["ChannelStats", "second_of"]

_EPS = 1e-9


def second_of(t: float) -> int:
    """The index of the 1 s bin holding time ``t`` [s] (robust to float rounding of ms ticks)."""
    return int(t + _EPS)


@dataclass(slots=True)
class ChannelStats:
    """Mutable counters of one channel direction.

    sent_packets, sent_bytes: what was handed to the channel
    delivered_packets, delivered_bytes: what came out, duplicates included
    delivered_duplicates: the duplicate copies among the delivered packets
    lost_random: lost to i.i.d. loss
    lost_burst: lost to Gilbert-Elliott burst loss
    lost_outage: sent during an outage
    dropped_queue: dropped by the drop-tail bandwidth queue
    duplicated: copies made (delivered or still in flight)
    reordered: packets held back by the reorder delay
    decode_errors: delivered packets the receiving endpoint could not decode
    latencies: one-way delay of each delivered packet, arrival - send [s]
    sent_packets_by_second, sent_bytes_by_second, delivered_bytes_by_second: counts per
        1 s bin of send (or arrival) time; bin k covers [k, k+1) s
    """

    sent_packets: int = 0
    sent_bytes: int = 0
    delivered_packets: int = 0
    delivered_bytes: int = 0
    delivered_duplicates: int = 0
    lost_random: int = 0
    lost_burst: int = 0
    lost_outage: int = 0
    dropped_queue: int = 0
    duplicated: int = 0
    reordered: int = 0
    decode_errors: int = 0
    latencies: list[float] = field(default_factory=list)
    sent_packets_by_second: list[int] = field(default_factory=list)
    sent_bytes_by_second: list[int] = field(default_factory=list)
    delivered_bytes_by_second: list[int] = field(default_factory=list)

    SENT_FIELDS: ClassVar[tuple[str, ...]] = (
        "sent_packets",
        "sent_bytes",
        "sent_packets_by_second",
        "sent_bytes_by_second",
    )
    """The counters kept where packets go in."""
    IMPAIRMENT_FIELDS: ClassVar[tuple[str, ...]] = (
        "lost_random",
        "lost_burst",
        "lost_outage",
        "dropped_queue",
        "duplicated",
        "reordered",
    )
    """The counters kept where the impairments are drawn; the rest are kept where packets
    come out (delivered, duplicates delivered, decode errors, latencies)."""

    @classmethod
    def combined(
        cls, sender: ChannelStats, receiver: ChannelStats, *, impaired_by: str = "sender"
    ) -> ChannelStats:
        """One direction's counters as a single simulated channel keeps them, from the copies
        kept at its two ends: what was sent from the sender's, what came out from the
        receiver's, and the impairments' from the end that drew them (``impaired_by``:
        "sender", as a simulated channel in a split run; "receiver", as a live link, whose
        seeded impairments act on arrival)."""
        if impaired_by not in ("sender", "receiver"):
            raise ConfigError(f"impaired_by must be 'sender' or 'receiver', got {impaired_by!r}")
        out = dataclasses.replace(receiver)
        taken = cls.SENT_FIELDS + (cls.IMPAIRMENT_FIELDS if impaired_by == "sender" else ())
        for name in taken:
            setattr(out, name, getattr(sender, name))
        for f in dataclasses.fields(out):  # its own lists, not the ends'
            value = getattr(out, f.name)
            if isinstance(value, list):
                setattr(out, f.name, list(value))
        return out

    def count_sent(self, size: int, t: float) -> None:
        """Count one packet of ``size`` bytes sent at ``t`` [s] (in its 1 s bin; before 0 s: bin 0)."""
        self.sent_packets += 1
        self.sent_bytes += size
        k = max(0, second_of(t))
        by_packets = self.sent_packets_by_second
        if k >= len(by_packets):
            grow = k + 1 - len(by_packets)
            by_packets.extend([0] * grow)
            self.sent_bytes_by_second.extend([0] * grow)
        by_packets[k] += 1
        self.sent_bytes_by_second[k] += size

    @property
    def lost(self) -> int:
        """Packets lost or dropped on purpose, all causes together."""
        return self.lost_random + self.lost_burst + self.lost_outage + self.dropped_queue

    def per_second(self, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Send rates over 1 s bins covering [0, duration).

        Returns (bin start times [s], packets sent per second [1/s], bits sent per second
        [bit/s]). A last bin shorter than 1 s holds what was sent in its whole second,
        scaled to a rate by its length: exact when ``duration`` is the run's length.
        """
        starts, width = _bins(duration)
        packets = _binned(self.sent_packets_by_second, len(starts)) / width
        bits = 8.0 * _binned(self.sent_bytes_by_second, len(starts)) / width
        return starts, packets, bits

    def delivered_bits_per_second(self, duration: float) -> tuple[np.ndarray, np.ndarray]:
        """(bin start times [s], bits delivered per second [bit/s]), binned by arrival time."""
        starts, width = _bins(duration)
        return starts, 8.0 * _binned(self.delivered_bytes_by_second, len(starts)) / width

    def latency_array(self) -> np.ndarray:
        """The one-way delays of the delivered packets [s], as an array."""
        return np.asarray(self.latencies, dtype=float)

    def summary(self, duration: float) -> dict[str, float | int]:
        """Rates, loss and latency over a run of ``duration`` [s], plus every counter.

        packet_rate_hz: sent packets / duration; bitrate_bps: sent bits / duration;
        delivered_rate_hz, delivered_bitrate_bps: the same for delivered packets;
        loss_rate: fraction of sent packets never delivered (duplicates do not make up for
        lost packets; packets still in flight count as not delivered);
        mean_latency_s, p50_latency_s, p99_latency_s, max_latency_s, latency_std_s: over
        delivered packets [s], NaN when none was delivered.
        """
        if not (math.isfinite(duration) and duration > 0):
            raise ConfigError(f"duration must be a finite number of seconds > 0, got {duration!r}")
        out: dict[str, float | int] = {
            "packet_rate_hz": self.sent_packets / duration,
            "bitrate_bps": 8.0 * self.sent_bytes / duration,
            "delivered_rate_hz": self.delivered_packets / duration,
            "delivered_bitrate_bps": 8.0 * self.delivered_bytes / duration,
            "loss_rate": self.lost / self.sent_packets if self.sent_packets else 0.0,
        }
        lat = self.latency_array()
        if lat.size:
            p50, p99 = np.percentile(lat, [50.0, 99.0])
            out.update(
                mean_latency_s=float(lat.mean()),
                p50_latency_s=float(p50),
                p99_latency_s=float(p99),
                max_latency_s=float(lat.max()),
                latency_std_s=float(lat.std()),
            )
        else:
            nan = math.nan
            out.update(
                mean_latency_s=nan,
                p50_latency_s=nan,
                p99_latency_s=nan,
                max_latency_s=nan,
                latency_std_s=nan,
            )
        out.update(self.counters())
        return out

    def counters(self) -> dict[str, int]:
        """Every integer counter, by name."""
        names = (
            "sent_packets",
            "sent_bytes",
            "delivered_packets",
            "delivered_bytes",
            "delivered_duplicates",
            "lost_random",
            "lost_burst",
            "lost_outage",
            "dropped_queue",
            "duplicated",
            "reordered",
            "decode_errors",
        )
        return {name: int(getattr(self, name)) for name in names}


def _bins(duration: float) -> tuple[np.ndarray, np.ndarray]:
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration must be a finite number of seconds > 0, got {duration!r}")
    n = max(1, math.ceil(duration - _EPS))
    starts = np.arange(n, dtype=float)
    width = np.minimum(1.0, duration - starts)
    return starts, width


def _binned(counts: list[int], n: int) -> np.ndarray:
    out = np.zeros(n, dtype=float)
    m = min(n, len(counts))
    out[:m] = counts[:m]
    return out
