"""One direction of a simulated link: bytes in at a send time, bytes out at their arrival.

Per packet sent, in this order:

1. outage: a packet sent inside an outage interval is lost;
2. bandwidth queue: the packet waits until the bottleneck is free, then takes
   ``8 * size / bandwidth_bps`` seconds to serialise; if it would wait longer than
   ``queue_limit_s`` it is dropped (drop-tail);
3. loss: the Gilbert-Elliott chain (stepped once per packet) and then the i.i.d. loss may
   drop it; such a packet has still used the bottleneck;
4. delay: base delay (constant, or the profile at the send time) plus jitter, clipped at
   0, plus ``reorder_delay`` for a reordered packet; with ``fifo`` a packet never arrives
   before the one sent ahead of it;
5. duplication: a packet that got through may get a copy with its own jitter draw (not
   reordered, and not using the bottleneck a second time).

Each impairment has its own random stream, spawned from the channel's generator, and an
enabled impairment consumes one draw for every packet sent whatever became of it; so for a
given seed, turning one impairment up or down leaves the others' draws unchanged.

Time is simulated: ``send`` must be called with non-decreasing times, and ``deliver(t)``
returns every packet that has arrived by ``t`` (with a 1 ns allowance for float rounding
of millisecond ticks).
"""

from __future__ import annotations

import math
from heapq import heappop, heappush

import numpy as np

from lagless.errors import LinkError
from lagless.link.impairments import (
    ChannelConfig,
    delay_function,
    jitter_stream,
    uniform_stream,
)
from lagless.link.stats import ChannelStats

__all__ = ["Channel"]

_EPS = 1e-9
_STREAMS = 7  # ge transition, ge loss, loss, jitter, duplicate, copy jitter, reorder

_Entry = tuple[float, int, bytes, float, bool]  # arrival, order, data, send time, is copy


class Channel:
    """One direction of a simulated link.

    config: the impairments
    rng: the generator every random draw of this channel derives from
    """

    def __init__(self, config: ChannelConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.stats = ChannelStats()
        self._heap: list[_Entry] = []
        self._order = 0
        self._last_send = -math.inf
        self._last_arrival = -math.inf
        self._free_at = -math.inf  # when the bottleneck finishes its current packet [s]
        self._bad = False  # Gilbert-Elliott state
        c = config
        g = rng.spawn(_STREAMS)
        self._ge = c.burst
        self._ge_step = uniform_stream(g[0]) if c.burst else None
        self._ge_loss = uniform_stream(g[1]) if c.burst else None
        self._loss = uniform_stream(g[2]) if c.loss > 0 else None
        self._jitter = jitter_stream(c, g[3]) if c.jitter > 0 else None
        self._dup = uniform_stream(g[4]) if c.duplicate > 0 else None
        self._dup_jitter = jitter_stream(c, g[5]) if c.jitter > 0 else None
        self._reorder = uniform_stream(g[6]) if c.reorder > 0 else None
        self._delay_at = delay_function(c.delay_profile) if c.delay_profile else None
        self._bit_time = 8.0 / c.bandwidth_bps if math.isfinite(c.bandwidth_bps) else 0.0
        self._plain = not (
            c.delay_profile
            or c.jitter > 0
            or c.loss > 0
            or c.burst
            or c.duplicate > 0
            or c.reorder > 0
            or self._bit_time > 0
            or c.outages
        )

    def pending(self) -> int:
        """Packets in flight (sent, neither lost nor delivered yet)."""
        return len(self._heap)

    def next_arrival(self) -> float | None:
        """The arrival time of the next packet in flight [s], or None."""
        return self._heap[0][0] if self._heap else None

    def least_delay(self) -> float:
        """The shortest one-way delay any packet can have [s]: the base delay, or 0 where
        jitter or a delay profile can shorten it."""
        c = self.config
        return 0.0 if (c.jitter > 0 or c.delay_profile) else float(c.delay)

    def in_flight(self) -> list[_Entry]:
        """The packets in flight, as (arrival, order, data, send time, is copy), in no order."""
        return list(self._heap)

    def clear_in_flight(self) -> None:
        """Forget the packets in flight (they were handed to another copy of this channel)."""
        self._heap.clear()

    def put_in_flight(self, entry: _Entry) -> None:
        """Take over one packet in flight from another copy of this channel (:meth:`in_flight`)."""
        heappush(self._heap, entry)

    def send(self, data: bytes, t: float) -> None:
        """Hand ``data`` to the channel at send time ``t`` [s]."""
        if t < self._last_send:
            raise LinkError(f"send times must not decrease: {t!r} s after {self._last_send!r} s")
        self._last_send = t
        n = len(data)
        self.stats.count_sent(n, t)
        if self._plain:
            heappush(self._heap, (t + self.config.delay, self._order, data, t, False))
            self._order += 1
            return
        self._send_impaired(data, n, t)

    def _send_impaired(self, data: bytes, n: int, t: float) -> None:
        c = self.config
        st = self.stats
        # One draw per enabled impairment and packet, whatever happens to the packet.
        lost_burst = False
        if self._ge is not None and self._ge_step is not None and self._ge_loss is not None:
            ge = self._ge
            u_loss = next(self._ge_loss)
            u_step = next(self._ge_step)
            if self._bad:
                lost_burst = u_loss < ge.loss_bad
                self._bad = not u_step < ge.p_bad_to_good
            else:
                lost_burst = u_loss < ge.loss_good
                self._bad = u_step < ge.p_good_to_bad
        lost_random = self._loss is not None and next(self._loss) < c.loss
        jitter = next(self._jitter) if self._jitter is not None else 0.0
        duplicate = self._dup is not None and next(self._dup) < c.duplicate
        reorder = self._reorder is not None and next(self._reorder) < c.reorder

        for start, end in c.outages:
            if start <= t < end:
                st.lost_outage += 1
                return
        depart = t
        if self._bit_time > 0:
            begin = self._free_at if self._free_at > t else t
            if begin - t > c.queue_limit_s:
                st.dropped_queue += 1
                return
            depart = begin + n * self._bit_time
            self._free_at = depart
        if lost_burst:
            st.lost_burst += 1
            return
        if lost_random:
            st.lost_random += 1
            return

        base = self._delay_at(t) if self._delay_at is not None else c.delay
        delay = base + jitter
        arrival = depart + (delay if delay > 0 else 0.0)
        if reorder:
            arrival += c.reorder_delay
            st.reordered += 1
        if c.fifo:
            if arrival < self._last_arrival:
                arrival = self._last_arrival
            self._last_arrival = arrival
        heap = self._heap
        heappush(heap, (arrival, self._order, data, t, False))
        self._order += 1
        if duplicate:
            st.duplicated += 1
            copy_jitter = next(self._dup_jitter) if self._dup_jitter is not None else 0.0
            delay = base + copy_jitter
            copy_arrival = depart + (delay if delay > 0 else 0.0)
            if c.fifo:
                if copy_arrival < self._last_arrival:
                    copy_arrival = self._last_arrival
                self._last_arrival = copy_arrival
            heappush(heap, (copy_arrival, self._order, data, t, True))
            self._order += 1

    def deliver(self, t: float) -> list[bytes]:
        """Every packet that has arrived by ``t`` [s], in arrival order (ties: send order)."""
        heap = self._heap
        limit = t + _EPS
        if not heap or heap[0][0] > limit:
            return []
        return [entry[2] for entry in self._pop_due(limit)]

    def deliver_timed(self, t: float) -> list[tuple[float, bytes]]:
        """Like :meth:`deliver`, with each packet's exact arrival time [s]."""
        heap = self._heap
        limit = t + _EPS
        if not heap or heap[0][0] > limit:
            return []
        return [(entry[0], entry[2]) for entry in self._pop_due(limit)]

    def _pop_due(self, limit: float) -> list[_Entry]:
        heap = self._heap
        st = self.stats
        latencies = st.latencies
        by_second = st.delivered_bytes_by_second
        due: list[_Entry] = []
        n_bytes = 0
        while heap and heap[0][0] <= limit:
            entry = heappop(heap)
            arrival, _, data, sent, copy = entry
            n = len(data)
            n_bytes += n
            if copy:
                st.delivered_duplicates += 1
            latencies.append(arrival - sent)
            k = int(arrival + _EPS)
            if k >= len(by_second):
                by_second.extend([0] * (k + 1 - len(by_second)))
            by_second[k] += n
            due.append(entry)
        st.delivered_packets += len(due)
        st.delivered_bytes += n_bytes
        return due
