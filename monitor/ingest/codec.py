"""The bus's signal definitions (``epg.dbc``, read by cantools) and the frame codec, both ways.

Meter, status and verdict frames go through cantools. Waveform blocks, the hot path (up to 10 kHz × 6 channels
per asset), are decoded and encoded with numpy from layouts *read from the DBC* — each sample signal's start bit,
length, byte order, sign, scale and offset — so that editing the DBC edits both paths; a layout numpy cannot
take (not byte-aligned, mixed scales, big-endian) is refused when the DBC loads, not misread.

Frame ids in the DBC are node 0's: an asset's node id (0 … 15) is added to the low :data:`NODE_BITS` bits of every
frame id, so that several machines share one bus with one stream each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import can
import cantools
import numpy as np

DBC_PATH = Path(__file__).with_name("epg.dbc")
NODE_BITS = 4
NODE_MASK = (1 << NODE_BITS) - 1
#: The channels of an asset, in the order of a window's columns: currents a, b, c, then line voltages.
CHANNELS = ("i_a", "i_b", "i_c", "v_ab", "v_bc", "v_ca")
#: Channel sets a window can be made of (bit k = CHANNELS[k]): phase a alone, three currents, all six.
CHANNEL_SETS = {0b000001: "phase a", 0b000111: "three currents", 0b111111: "currents and voltages"}
#: The waveform messages: name → (first channel index in CHANNELS). Their quantity is the sample signals' unit.
WAVE_MESSAGES = {"EPG_WaveCurrent": 0, "EPG_WaveVoltage": 3, "EPG_WaveCurrentFD": 0, "EPG_WaveVoltageFD": 3}
METER_MESSAGES = ("EPG_MeterCurrent", "EPG_MeterVoltage", "EPG_MeterStatus")
STATUS_MESSAGE = "EPG_MeterStatus"
VERDICT_MESSAGE = "EPG_Verdict"
VERDICT_STATUS = ("classified", "abstained", "implausible", "refused", "window_refused")
REGIMES = ("unknown", "periodic", "quasi_periodic", "chaotic")


@lru_cache(maxsize=4)
def database(path: Path = DBC_PATH) -> cantools.database.can.Database:
    """The DBC (cached: it is parsed once per process)."""
    return cantools.database.load_file(str(path), strict=True)


@dataclass(frozen=True)
class Field:
    """An unsigned little-endian header field: bits ``start`` … ``start + length - 1`` of the header word."""

    start: int
    length: int

    @property
    def modulo(self) -> int:
        return 1 << self.length

    def read(self, header: np.ndarray) -> np.ndarray:
        return (header >> self.start) & (self.modulo - 1)

    def word(self, value: np.ndarray) -> np.ndarray:
        return (np.asarray(value, dtype=np.uint64) & (self.modulo - 1)) << self.start


@dataclass(frozen=True)
class BlockLayout:
    """A waveform block's layout from the DBC: a little-endian header (Channel, Counter, FirstSample) in the first
    ``header_bytes`` bytes, then ``samples`` little-endian integers of ``sample_bytes`` bytes, one scale and offset."""

    name: str
    frame_id: int
    length: int
    fd: bool
    first_channel: int
    unit: str
    header_bytes: int
    channel: Field
    counter: Field
    first_sample: Field
    sample_dtype: np.dtype
    samples: int
    scale: float
    offset: float

    def decode(self, data: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(channel, counter, first sample, samples (m, ``samples``) in the unit) of ``data`` (m, length) uint8."""
        header = np.zeros(data.shape[0], dtype=np.uint64)
        for k in range(self.header_bytes):
            header |= data[:, k].astype(np.uint64) << np.uint64(8 * k)
        raw = data[:, self.header_bytes:self.header_bytes + self.samples * self.sample_dtype.itemsize]
        codes = np.ascontiguousarray(raw).view(self.sample_dtype)
        values = codes * self.scale + self.offset if self.offset else codes * self.scale
        return (self.channel.read(header).astype(np.int64), self.counter.read(header).astype(np.int64),
                self.first_sample.read(header).astype(np.int64), values)

    def codes(self, values: np.ndarray) -> tuple[np.ndarray, int]:
        """Integer codes of ``values`` (in the unit) rounded and clipped to the sample type, and how many clipped."""
        info = np.iinfo(self.sample_dtype)
        codes = np.round((np.asarray(values, dtype=float) - self.offset) / self.scale)
        clipped = int(np.count_nonzero((codes < info.min) | (codes > info.max)))
        return np.clip(codes, info.min, info.max).astype(self.sample_dtype), clipped

    def encode(self, channel: int, counter: np.ndarray, first_sample: np.ndarray, codes: np.ndarray) -> np.ndarray:
        """Payloads (m, length) uint8 of blocks of ``codes`` (m, ``samples``) with their headers."""
        m = codes.shape[0]
        header = self.channel.word(np.full(m, channel)) | self.counter.word(counter) | self.first_sample.word(
            first_sample)
        out = np.zeros((m, self.length), dtype=np.uint8)
        for k in range(self.header_bytes):
            out[:, k] = (header >> np.uint64(8 * k)) & np.uint64(0xFF)
        body = np.ascontiguousarray(codes, dtype=self.sample_dtype).view(np.uint8).reshape(m, -1)
        out[:, self.header_bytes:self.header_bytes + body.shape[1]] = body
        return out


def block_layout(message: cantools.database.can.Message, first_channel: int) -> BlockLayout:
    """The numpy layout of a waveform message, or ValueError naming what the fast path cannot read."""
    by_name = {s.name: s for s in message.signals}
    header = [by_name.get(n) for n in ("Channel", "Counter", "FirstSample")]
    samples = sorted((s for s in message.signals if s.name.startswith("Sample")), key=lambda s: int(s.name[6:]))

    def refuse(why: str) -> ValueError:
        return ValueError(f"{message.name} in the DBC: {why} (the waveform decoder needs little-endian, "
                          "byte-aligned samples after a little-endian header)")

    if None in header or not samples:
        raise refuse("needs Channel, Counter, FirstSample and Sample0 … signals")
    for s in header:
        if s.byte_order != "little_endian" or s.is_signed or s.scale != 1 or s.offset != 0:
            raise refuse(f"header signal {s.name} is not an unsigned little-endian integer")
    header_bits = max(s.start + s.length for s in header)
    header_bytes = math.ceil(header_bits / 8)
    width = samples[0].length
    if width not in (8, 16, 32):
        raise refuse(f"samples of {width} bits")
    for k, s in enumerate(samples):
        if (s.name != f"Sample{k}" or s.byte_order != "little_endian" or s.length != width
                or s.start != 8 * header_bytes + k * width or s.scale != samples[0].scale
                or s.offset != samples[0].offset or s.is_signed != samples[0].is_signed):
            raise refuse(f"{s.name} is out of the sequence of Sample0's layout")
    dtype = np.dtype(f"<{'i' if samples[0].is_signed else 'u'}{width // 8}")
    return BlockLayout(message.name, message.frame_id, message.length, bool(message.is_fd), first_channel,
                       samples[0].unit or "", header_bytes, *(Field(s.start, s.length) for s in header), dtype,
                       len(samples), float(samples[0].scale), float(samples[0].offset))


@lru_cache(maxsize=4)
def block_layouts(path: Path = DBC_PATH) -> dict[str, BlockLayout]:
    """Every waveform message's layout, by name."""
    db = database(path)
    return {name: block_layout(db.get_message_by_name(name), first) for name, first in WAVE_MESSAGES.items()}


def frame_id(message: str, node: int, path: Path = DBC_PATH) -> int:
    """The frame id of ``message`` sent by (or about) asset ``node``."""
    if not 0 <= node <= NODE_MASK:
        raise ValueError(f"node id {node} is outside 0 … {NODE_MASK}")
    return database(path).get_message_by_name(message).frame_id | node


def split_id(arbitration_id: int) -> tuple[int, int]:
    """(node 0's frame id, node id) of a frame id."""
    return arbitration_id & ~NODE_MASK, arbitration_id & NODE_MASK


def encode_message(message: str, node: int, values: dict, timestamp: float = 0.0,
                   path: Path = DBC_PATH) -> can.Message:
    """A meter, status or verdict frame through cantools (its limits checked)."""
    m = database(path).get_message_by_name(message)
    return can.Message(timestamp=timestamp, arbitration_id=m.frame_id | node, is_extended_id=False,
                       data=m.encode(values, strict=True), is_fd=bool(m.is_fd), bitrate_switch=bool(m.is_fd))


def verdict_values(result: dict, sequence: int, model_hash: str) -> dict:
    """The verdict frame's signals for one window's result (:class:`monitor.ingest.ingestion.WindowResult`
    dict): the regime, the status (``window_refused`` when ingestion refused the window), the probability of
    the label (0 for none), the period (0 for none), ``sequence`` modulo 256 and the model hash's first 32 bits."""
    prediction = result.get("prediction")
    if prediction is None:
        regime, status, probability, period = "unknown", "window_refused", 0.0, 0
    else:
        regime, status = prediction["label"], prediction["status"]
        probability = prediction["probabilities"].get(regime, 0.0)
        period = prediction["period"] or 0
    return {"Regime": REGIMES.index(regime), "Status": VERDICT_STATUS.index(status),
            "Probability": min(round(probability / 0.004) * 0.004, 1.0), "Period": min(int(period), 255),
            "Sequence": sequence % 256, "ModelHash": int(model_hash[:8], 16) if model_hash else 0}
