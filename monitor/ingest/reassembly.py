"""Stream reassembly per asset and channel: rolling counters, order and gaps checked, windows of the model's length.

Each waveform block carries its channel, a rolling counter and its first sample's index modulo 2^k on the asset's
sample clock. A block continues its channel when the counter advances by one, the index by the block's samples
and its timestamp does not go back; a block that fails is a *defect* — a gap (samples missing, their count from
the index, the wraps it cannot see from the timestamps), a counter jump (the block's samples dropped), a duplicate
or an out-of-order timestamp (skipped) — and every window overlapping a defect is refused with its reason, as is a
window across a change of the declared rate or channel set ("mixed rate"). The channels of an asset share one
sample clock, so their samples line up by index; a window is cut when every channel of its set holds it, or
refused for the missing samples once another channel is :data:`SLACK_S` past its end. After a refused window the
next starts at the first sample every channel holds, so a long gap costs a bounded number of refusals.

A block whose counter and index both go on from the last one continues its channel however long the silence
before it: that is a *pause* (counted), a sender whose clock slipped while it waited for its solver (``epg
sensor``) or a paused player. With ``epg.dbc``'s 4-bit counter, 10-bit index and blocks of 3 or 31 samples a loss
leaves both going on only when it is a multiple of 1024 blocks (1 in 1024 for a loss of random length), so reading
such a silence as lost turns — as this module once did at the stream's pace — is nearly always wrong: a live
``epg demo``'s 0.87 s slip became 17408 "missing" samples, two refused windows and every later window 1.7 s late
against the scenario's clock.

Losses the index cannot count (whole turns of its modulus, where the counter does not go on) are inferred from
the time between blocks at the stream's *pace*: the samples it delivers per second of its own timestamps,
measured over :data:`PACE_SPAN_S` (again after a pause), which is its declared rate only when it is sent in real
time — a log played at a fifth of its pace that loses 0.7 s of its signal is silent for 3.5 s of its own clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from monitor.ingest.codec import CHANNEL_SETS, CHANNELS
from monitor.ingest.stats import IngestStats
from monitor.quality import Reason
from sim.sensor import edge_samples

#: How far (s) one channel may run ahead of another before the window the other lacks is refused.
SLACK_S = 0.5
#: Samples buffered at most per asset, in window lengths: a jump beyond it restarts the asset's windows.
MAX_SPAN_WINDOWS = 4
#: The span (s of the stream's timestamps) its pace is measured over, again after each span.
PACE_SPAN_S = 1.0


@dataclass(frozen=True)
class Defect:
    """Samples ``lo`` … ``hi - 1`` on the asset's clock that a window must not contain, and why."""

    lo: int
    hi: int
    reason: Reason


@dataclass(frozen=True)
class WindowCut:
    """One window of an asset's stream: its samples (``current_a`` (n,) or (n, 3), ``voltage_v`` (n, 3) or None)
    at ``fs_hz``, or ``reasons`` why it is refused (then the arrays are None)."""

    node: int
    index: int
    start_sample: int
    t_start_s: float
    fs_hz: float
    channels: int
    current_a: np.ndarray | None
    voltage_v: np.ndarray | None
    reasons: tuple[Reason, ...] = ()


@dataclass
class _Channel:
    next_abs: int | None = None
    counter: int = 0
    first: int = 0
    ts: float = -math.inf
    jumped: int | None = None  # the counter of a block refused for its counter: the sequence may go on from it


@dataclass(eq=False)
class AssetStream:
    """The channels of one asset (node), their samples and defects, and the windows they give."""

    node: int
    window_s: float
    hop_s: float
    model_fs_hz: float
    stats: IngestStats
    rate_hz: float | None = None
    mask: int | None = None
    ready: list[WindowCut] = field(default_factory=list)
    _channels: list[_Channel] = field(default_factory=lambda: [_Channel() for _ in CHANNELS])
    _base: int = 0
    _buf: np.ndarray = field(default_factory=lambda: np.zeros((len(CHANNELS), 0)))
    _valid: np.ndarray = field(default_factory=lambda: np.zeros((len(CHANNELS), 0), dtype=bool))
    _reached: np.ndarray = field(default_factory=lambda: np.full(len(CHANNELS), -1, dtype=np.int64))
    _defects: list[Defect] = field(default_factory=list)
    _next_start: int | None = None
    _index: int = 0
    _clock: tuple[int, float] | None = None  # (sample after the latest accepted block, its timestamp)
    _recent: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    _pace_from: tuple[int, float] | None = None  # (sample, timestamp) the pace's present span started at
    _pace_hz: float | None = None

    # -- stream declaration ------------------------------------------------------------------------------------
    def declare(self, rate_hz: float, mask: int, ts: float) -> None:
        """The meter status's stream rate and channel set; a change inside a window refuses that window."""
        if (rate_hz, mask) == (self.rate_hz, self.mask):
            return
        if self.rate_hz is not None and self._clock is not None:
            pos = self._clock[0]
            what = (f"the stream rate changed from {self.rate_hz:g} to {rate_hz:g} Hz" if rate_hz != self.rate_hz
                    else f"the channel set changed from {self.mask:#08b} to {mask:#08b}")
            self._defects.append(Defect(pos - 1, pos + 1, Reason("mixed_rate", f"{what} at t = {ts:.3f} s")))
            self.stats.count("stream_changes")
        self.rate_hz, self.mask = rate_hz, mask
        self._pace_from = self._pace_hz = None

    @property
    def pace_hz(self) -> float:
        """Samples per second of the stream's timestamps, which losses are inferred at: measured once
        :data:`PACE_SPAN_S` of timestamps are in, the declared rate until then."""
        return self._pace_hz or self.rate_hz

    @property
    def window_samples(self) -> int:
        """Samples per window at the stream's rate: the model's window, plus the anti-alias filter's edges when
        the stream is faster than the model (:func:`monitor.recording.model_window` decimates and drops them)."""
        n = round(self.window_s * self.rate_hz)
        return n + 2 * edge_samples(self.rate_hz, self.model_fs_hz) if self.rate_hz > self.model_fs_hz else n

    # -- blocks ------------------------------------------------------------------------------------------------
    def add(self, k: int, counter: np.ndarray, first: np.ndarray, ts: np.ndarray, values: np.ndarray,
            seq: np.ndarray, counter_modulo: int, first_modulo: int) -> None:
        """Blocks of channel ``k`` in arrival order: counters, first-sample indices (modulo their fields),
        timestamps (s), samples (m, samples per block) and arrival numbers (increasing over all frames);
        :meth:`decide` cuts the windows they complete."""
        if self.rate_hz is None:
            self.stats.skip("before_stream_info", len(ts))
            return
        ch, spf = self._channels[k], values.shape[1]
        tol = _tolerance_s(spf, counter_modulo, first_modulo, self.pace_hz)
        if ch.next_abs is not None:
            c_prev = np.concatenate(([ch.counter], counter[:-1]))
            f_prev = np.concatenate(([ch.first], first[:-1]))
            t_prev = np.concatenate(([ch.ts], ts[:-1]))
            dt = ts - t_prev
            if np.all(((counter - c_prev) % counter_modulo == 1) & ((first - f_prev - spf) % first_modulo == 0)
                      & (dt >= 0)):
                if (paused := int(np.count_nonzero(dt >= tol))):
                    self._paused(paused)
                self._write(k, ch.next_abs, values.reshape(-1), len(ts) * spf, float(ts[-1]))
                self._arrived(k, seq, ch.next_abs + spf * np.arange(1, len(ts) + 1), ts)
                ch.next_abs += len(ts) * spf
                ch.counter, ch.jumped, ch.first, ch.ts = int(counter[-1]), None, int(first[-1]), float(ts[-1])
                return
        placed = []
        for j in range(len(ts)):
            if self._block(k, int(counter[j]), int(first[j]), float(ts[j]), int(seq[j]), values[j], counter_modulo,
                           first_modulo, tol):
                placed.append((int(seq[j]), self._channels[k].next_abs, float(ts[j])))
        if placed:
            a = np.array(placed)
            self._arrived(k, a[:, 0], a[:, 1], a[:, 2])

    def _arrived(self, k: int, seq: np.ndarray, end: np.ndarray, ts: np.ndarray) -> None:
        """Note where channel ``k``'s latest blocks went (arrival number, sample after the block, timestamp), with
        the block before them: what :meth:`_place` reads the asset's clock from."""
        old = self._recent.get(k)
        if old is not None:
            seq, end, ts = (np.concatenate((o[-1:], x)) for o, x in zip(old, (seq, end, ts), strict=True))
        self._recent[k] = (np.asarray(seq, dtype=float), np.asarray(end, dtype=float), np.asarray(ts, dtype=float))

    def _block(self, k: int, counter: int, first: int, ts: float, seq: int, values: np.ndarray, counter_modulo: int,
               first_modulo: int, tol: float) -> bool:
        """One block that the vectorised check did not pass; True when its samples were placed."""
        ch, spf = self._channels[k], values.shape[0]
        if ch.next_abs is None:
            start = self._place(first, ts, seq, spf, first_modulo, None)
        elif counter == ch.counter and first == ch.first:
            self.stats.skip("duplicate")
            return False
        elif ts < ch.ts:
            self.stats.skip("out_of_order")
            return False
        else:
            d_first = (first - ch.first - spf) % first_modulo
            counted = (counter - ch.counter - 1) % counter_modulo == 0 or (
                ch.jumped is not None and (counter - ch.jumped - 1) % counter_modulo == 0)
            if d_first == 0 and ts - ch.ts < tol and not counted:
                self.stats.skip("bad_counter")
                self._defects.append(Defect(ch.next_abs, ch.next_abs + spf, Reason(
                    "counter_jump", f"{CHANNELS[k]}: counter {ch.counter} → {counter} at t = {ts:.3f} s (the "
                                    "block dropped)")))
                ch.next_abs += spf
                ch.counter, ch.jumped, ch.first, ch.ts = (ch.counter + 1) % counter_modulo, counter, first, ts
                return False
            if d_first == 0 and (ts - ch.ts < tol or counted):
                if ts - ch.ts >= tol:
                    self._paused(1)
                start = ch.next_abs
            else:
                start = self._place(first, ts, seq, spf, first_modulo, ch.next_abs)
                lost = start - ch.next_abs
                self.stats.count("gaps")
                self._defects.append(Defect(ch.next_abs, start, Reason(
                    "gap", f"{CHANNELS[k]}: {lost} samples ({lost / self.rate_hz:.3f} s) missing after "
                           f"t = {ch.ts:.3f} s")))
        self._write(k, start, values, spf, ts)
        ch.next_abs = start + spf
        ch.counter, ch.jumped, ch.first, ch.ts = counter, None, first, ts
        return True

    def _paused(self, n: int) -> None:
        """``n`` blocks came after a pause: counted, and the pace's span starts again after it (a pause inside
        the span would lower the pace and with it every tolerance and inferred loss that follows)."""
        self.stats.count("pauses", n)
        self._pace_from = None

    def _place(self, first: int, ts: float, seq: int, spf: int, first_modulo: int, floor: int | None) -> int:
        """The clock position of a block that does not continue its channel: the value ≡ ``first`` (mod
        ``first_modulo``) nearest to where the asset's clock puts it, never before ``floor``. The clock is read
        from the block of any channel that arrived last before this one (arrival order, not timestamps: a sender
        that bursts stamps many blocks with one time), moved on by the time between the two."""
        best = None
        for seqs, ends, stamps in self._recent.values():
            j = int(np.searchsorted(seqs, seq)) - 1
            if j >= 0 and (best is None or seqs[j] > best[0]):
                best = (seqs[j], ends[j], stamps[j])
        if best is None:
            return first
        predicted = best[1] + (ts - best[2]) * self.pace_hz - spf
        start = first + first_modulo * round((predicted - first) / first_modulo)
        if floor is not None and start < floor:
            start += first_modulo * math.ceil((floor - start) / first_modulo)
        return int(start)

    def _write(self, k: int, start: int, values: np.ndarray, n: int, ts: float) -> None:
        """Samples ``start`` … ``start + n - 1`` of channel ``k``, in a block stamped ``ts``; what lies before the
        buffer (windows already decided) is counted and left out."""
        if self._next_start is None:
            self._next_start = self._base = start
        if start < self._base:
            late = min(self._base - start, n)
            self.stats.skip("late_samples", late)
            values, n, start = values[late:], n - late, start + late
            if n == 0:
                return
        end = start + n
        if end - self._base > MAX_SPAN_WINDOWS * self.window_samples:
            self._restart(start)
        self._reserve(end)
        lo = start - self._base
        self._buf[k, lo:lo + n] = values
        self._valid[k, lo:lo + n] = True
        self._reached[k] = max(self._reached[k], end)
        if self._clock is None or end >= self._clock[0]:
            self._clock = (end, ts)
            if self._pace_from is None:
                self._pace_from = (end, ts)
            elif ts - self._pace_from[1] >= PACE_SPAN_S:
                self._pace_hz = (end - self._pace_from[0]) / (ts - self._pace_from[1])
                self._pace_from = (end, ts)

    # -- windows -----------------------------------------------------------------------------------------------
    def decide(self, slack: int | None = None) -> None:
        """Cut or refuse every window the channels have passed (after the blocks of all channels of a batch are
        added, so that one channel's blocks do not refuse a window the others' blocks in the batch complete)."""
        if self.mask is None or self._next_start is None:
            return
        rate = self.rate_hz
        n = self.window_samples
        slack = round(SLACK_S * rate) if slack is None else slack
        need = [k for k in range(len(CHANNELS)) if self.mask >> k & 1]
        while True:
            s = self._next_start
            reached = self._reached[need]
            if reached.min() < s + n and reached.max() < s + n + slack:
                return
            lo = s - self._base
            valid = self._valid[need, lo:lo + n]
            complete = valid.shape[1] == n and bool(valid.all())
            reasons = tuple(dict.fromkeys(d.reason for d in self._defects if d.lo < s + n and d.hi > s))
            if not complete and not reasons:
                reasons = tuple(Reason("gap", f"{CHANNELS[k]}: {int(n - v.sum())} of {n} samples missing")
                                for k, v in zip(need, valid, strict=True) if not v.all())
            if self.mask not in CHANNEL_SETS:
                reasons += (Reason("channel_set", f"channels {self.mask:#08b} are none of the window's sets "
                                                  "(phase a; three currents; currents and voltages)"),)
            if rate < self.model_fs_hz:
                reasons += (Reason("slow_stream", f"the stream runs at {rate:g} Hz, under the model's "
                                                  f"{self.model_fs_hz:g} Hz: not classified"),)
            t_start = self._clock[1] - (self._clock[0] - 1 - s) / rate
            if reasons:
                cut = WindowCut(self.node, self._index, s, t_start, rate, self.mask, None, None, reasons)
            else:
                block = self._buf[:, lo:lo + n]
                current = block[0].copy() if self.mask & 0b110 == 0 else block[:3].T.copy()
                voltage = block[3:].T.copy() if self.mask >> 3 else None
                cut = WindowCut(self.node, self._index, s, t_start, rate, self.mask, current, voltage)
            self.ready.append(cut)
            self._index += 1
            self._advance(s + round(self.hop_s * rate), refused=bool(reasons), need=need)

    def _advance(self, start: int, *, refused: bool, need: list[int]) -> None:
        """Move the next window's start to ``start`` — after a refusal, on to the first sample every channel
        holds — and drop what no window needs any more."""
        if refused:
            lo = start - self._base
            held = self._valid[need, lo:].all(axis=0)
            if held.size and not held[0]:
                first = np.flatnonzero(held)
                start += int(first[0]) if first.size else held.size
        self._next_start = start
        self._defects = [d for d in self._defects if d.hi > start]
        shift = min(start, int(self._reached.max())) - self._base
        if shift > 0:
            self._buf = self._buf[:, shift:]
            self._valid = self._valid[:, shift:]
            self._base += shift

    def _restart(self, start: int) -> None:
        """A block far beyond the buffered samples: the pending window is refused for the jump, windows restart."""
        if self.mask is not None and self._next_start is not None and self._next_start < start:
            reasons = tuple(dict.fromkeys(d.reason for d in self._defects if d.hi > self._next_start)) or (
                Reason("gap", f"the stream jumped {start - self._next_start} samples ahead"),)
            t_start = self._clock[1] - (self._clock[0] - 1 - self._next_start) / self.rate_hz
            self.ready.append(WindowCut(self.node, self._index, self._next_start, t_start, self.rate_hz, self.mask,
                                        None, None, reasons))
            self._index += 1
        self.stats.count("stream_restarts")
        self._buf = np.zeros((len(CHANNELS), 0))
        self._valid = np.zeros((len(CHANNELS), 0), dtype=bool)
        self._base = self._next_start = start
        self._defects = [d for d in self._defects if d.hi > start]
        self._pace_from = self._pace_hz = None

    def _reserve(self, end: int) -> None:
        size = end - self._base
        if size > self._buf.shape[1]:
            cap = max(size, 2 * self._buf.shape[1], 4096)
            buf = np.zeros((len(CHANNELS), cap))
            valid = np.zeros((len(CHANNELS), cap), dtype=bool)
            buf[:, :self._buf.shape[1]] = self._buf
            valid[:, :self._valid.shape[1]] = self._valid
            self._buf, self._valid = buf, valid

    def flush(self) -> None:
        """At the end of the stream: the windows some channel has passed are decided; a window no channel
        finished is counted as incomplete."""
        self.decide(slack=0)
        if self._next_start is not None and self._reached.max() > self._next_start:
            self.stats.count("windows_incomplete_at_end")


def _tolerance_s(spf: int, counter_modulo: int, first_modulo: int, rate_hz: float) -> float:
    """Half the time after which a loss of blocks brings counter and index back to where they were: the longest
    silence (s) a block can follow and still be read as continuing its channel."""
    frames = counter_modulo
    while (frames * spf) % first_modulo:
        frames += counter_modulo
    return frames * spf / rate_hz / 2
