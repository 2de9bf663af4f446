"""The one ingestion path, live bus and replay alike: frames → checked, decoded, reassembled → windows →
classified by an injected ``classify(window) -> dict`` (``Prediction.to_dict()``-shaped) → results, each with its
asset's sequential verdict over the windows so far (:mod:`monitor.sequential`).

Bad input never stops it: error and remote frames, unknown or other assets' ids, FD frames where classic ones
are defined (and back), wrong lengths, bad channels are counted by reason and skipped (:mod:`monitor.ingest.stats`);
counters, order and gaps are the reassembly's (:mod:`monitor.ingest.reassembly`); a classifier that raises gives
a window result with the error, counted, and the next window goes on.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import can
import numpy as np

from monitor import feature_ranges
from monitor.classifier import Prediction, classify_window
from monitor.ingest.codec import (
    CHANNEL_SETS,
    METER_MESSAGES,
    NODE_MASK,
    STATUS_MESSAGE,
    VERDICT_MESSAGE,
    block_layouts,
    database,
)
from monitor.ingest.reassembly import AssetStream, WindowCut
from monitor.ingest.stats import IngestStats
from monitor.sequential import AssetVerdicts
from monitor.serving import ServedModel, warm_up_window
from monitor.window import Window
from sim.asset import Asset

log = logging.getLogger(__name__)

Classify = Callable[[Window], dict]
#: Frames decoded together (about half a second of the FD six-channel stream): the channels of a batch are all
#: added before windows are cut, so a batch must stay well inside reassembly.SLACK_S of every channel.
BATCH_FRAMES = 1024


class PredictionDict(dict):
    """:meth:`Prediction.to_dict` with the features beyond the model's training range (``outside_training_range``,
    :func:`monitor.feature_ranges.check`), keeping the prediction it came from (its spectrum and speed estimate,
    which the asset history records: :mod:`monitor.ingest.recorder`)."""

    def __init__(self, prediction: Prediction, outside_training_range: dict | None = None) -> None:
        super().__init__(prediction.to_dict(), outside_training_range=outside_training_range)
        self.prediction = prediction


class LocalClassifier:
    """In-process classification, as ``epg classify`` does it: the served model's window of the stream
    (:meth:`monitor.serving.ServedModel.window`), then :func:`monitor.classifier.classify_window`."""

    def __init__(self, served: ServedModel) -> None:
        self.served = served

    def __call__(self, window: Window) -> PredictionDict:
        w = self.served.window(window.current_a, window.voltage_v, window.fs_hz, window.asset)
        p = classify_window(self.served.model, w)
        return PredictionDict(p, feature_ranges.check(self.served.card, p.evidence))

    def warm_up(self, asset: Asset) -> None:
        """Classify one :func:`warm_up_window`, so that the lazy imports and first-call costs are paid before the
        bus is read, not while its frames queue up."""
        self(warm_up_window(asset, self.served.sample_rate_hz, self.served.window_s))


@dataclass(frozen=True)
class _Route:
    kind: str  # "wave", "meter", "verdict"
    node: int
    fd: bool
    length: int
    name: str


class Ingestion:
    """Frames in (:meth:`feed`, in batches, in arrival order), window results out (dicts, also to ``on_result``).

    ``asset``: the machine data every window carries, but those of the nodes in ``assets`` (node → machine: a
    registered asset's); ``nodes``: the asset node ids to ingest (None: all);
    ``window_s``/``hop_s``: window length and hop (s) at ``model_fs_hz``, the model's rate."""

    def __init__(self, classify: Classify, asset: Asset, *, model_fs_hz: float, window_s: float, hop_s: float,
                 nodes: set[int] | None = None, stats: IngestStats | None = None,
                 on_result: Callable[[dict], None] | None = None, assets: dict[int, Asset] | None = None) -> None:
        if not hop_s > 0:
            raise ValueError(f"the hop must be positive, got {hop_s} s")
        self.classify, self.asset, self.nodes, self.assets = classify, asset, nodes, dict(assets or {})
        self.model_fs_hz, self.window_s, self.hop_s = model_fs_hz, window_s, hop_s
        self.stats = stats or IngestStats()
        self.on_result = on_result
        self.streams: dict[int, AssetStream] = {}
        self.meters: dict[int, dict[str, float]] = {}
        self._layouts = block_layouts()
        self._routes = self._route_table()
        self._seq = 0  # frames fed so far: the arrival number of each block
        #: Per node, the evidence over its consecutive windows (monitor.sequential; in memory, this process's).
        self.verdicts = AssetVerdicts()

    def _route_table(self) -> dict[int, _Route]:
        db = database()
        routes = {}
        for m in db.messages:
            kind = ("wave" if m.name in self._layouts else "meter" if m.name in METER_MESSAGES
                    else "verdict" if m.name == VERDICT_MESSAGE else None)
            if kind is None:
                continue
            for node in range(NODE_MASK + 1):
                routes[m.frame_id | node] = _Route(kind, node, bool(m.is_fd), m.length, m.name)
        return routes

    def stream(self, node: int) -> AssetStream:
        if node not in self.streams:
            self.streams[node] = AssetStream(node, self.window_s, self.hop_s, self.model_fs_hz, self.stats)
        return self.streams[node]

    def feed(self, messages: Iterable[can.Message]) -> list[dict]:
        """Ingest a batch of frames; the results of the windows it completed."""
        routes, nodes, stats = self._routes, self.nodes, self.stats
        groups: dict[int, tuple[list[float], list[bytes], list[int]]] = {}
        results: list[dict] = []
        n = 0
        for m in messages:
            n += 1
            if n % BATCH_FRAMES == 0:
                results += self._ingest(groups)
                groups = {}
            if m.is_error_frame:
                stats.skip("error_frame")
                continue
            if m.is_remote_frame:
                stats.skip("remote_frame")
                continue
            route = None if m.is_extended_id else routes.get(m.arbitration_id)
            if route is None:
                stats.skip("unknown_id")
                continue
            if nodes is not None and route.node not in nodes:
                stats.skip("other_asset")
                continue
            if m.is_fd != route.fd:
                stats.skip("fd_frame_for_classic" if m.is_fd else "classic_frame_for_fd")
                continue
            if m.dlc != route.length or len(m.data) != route.length:
                stats.skip("wrong_dlc")
                continue
            if route.kind == "wave":
                group = groups.get(m.arbitration_id)
                if group is None:
                    group = groups[m.arbitration_id] = ([], [], [])
                group[0].append(m.timestamp)
                group[1].append(m.data)
                group[2].append(self._seq + n)
            elif route.kind == "meter":
                values = self._decode(route, m)
                if values is None:
                    continue
                if route.name == STATUS_MESSAGE and self._changes(route.node, values):
                    results += self._ingest(groups)  # the blocks before a new declaration go under the old one
                    groups = {}
                self._meter(route, m, values)
            else:
                stats.skip("verdict_frame")
        stats.read(n)
        self._seq += n
        return results + self._ingest(groups)

    def flush(self) -> list[dict]:
        """At the end of a log or on stop: windows any channel has passed are decided and returned."""
        for s in self.streams.values():
            s.flush()
        return self._results()

    def _decode(self, route: _Route, m: can.Message) -> dict | None:
        try:
            return database().decode_message(m.arbitration_id & ~NODE_MASK, m.data, decode_choices=False)
        except Exception as exc:  # noqa: BLE001 — cantools raises several types on a payload it cannot read
            self.stats.skip("undecodable")
            log.debug("undecodable %s: %s", route.name, exc)
            return None

    def _changes(self, node: int, values: dict) -> bool:
        s = self.streams.get(node)
        return s is None or (float(values["WaveRate"]), int(values["WaveChannels"])) != (s.rate_hz, s.mask)

    def _meter(self, route: _Route, m: can.Message, values: dict) -> None:
        self.meters.setdefault(route.node, {}).update({k: float(v) for k, v in values.items()})
        if route.name == STATUS_MESSAGE:
            rate, mask = float(values["WaveRate"]), int(values["WaveChannels"])
            if rate <= 0 or mask == 0:
                self.stats.skip("no_stream_declared")
                return
            self.stream(route.node).declare(rate, mask, m.timestamp)

    def _ingest(self, groups: dict[int, tuple[list[float], list[bytes], list[int]]]) -> list[dict]:
        touched = set()
        for aid, (stamps, payloads, arrivals) in groups.items():
            route = self._routes[aid]
            layout = self._layouts[route.name]
            data = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads), layout.length)
            channel, counter, first, values = layout.decode(data)
            ts = np.asarray(stamps, dtype=float)
            seq = np.asarray(arrivals, dtype=np.int64)
            stream = self.stream(route.node)
            touched.add(stream)
            for c in np.unique(channel).tolist():
                sel = channel == c
                if c >= 3:
                    self.stats.skip("bad_channel", int(sel.sum()))
                    continue
                if sel.all():
                    args = counter, first, ts, values, seq
                else:
                    args = counter[sel], first[sel], ts[sel], values[sel], seq[sel]
                stream.add(layout.first_channel + c, *args, layout.counter.modulo, layout.first_sample.modulo)
        for stream in touched:
            stream.decide()
        return self._results()

    def _results(self) -> list[dict]:
        out = []
        for s in self.streams.values():
            cuts, s.ready = s.ready, []
            out += [self._result(c) for c in cuts]
        return out

    def _result(self, cut: WindowCut) -> dict:
        result = {"asset": cut.node, "window": cut.index, "t_start_s": cut.t_start_s, "start_sample": cut.start_sample,
                  "fs_hz": cut.fs_hz, "channels": CHANNEL_SETS.get(cut.channels, f"{cut.channels:#08b}"),
                  "meters": dict(self.meters.get(cut.node, {})), "prediction": None,
                  "refused": [{"code": r.code, "message": r.message} for r in cut.reasons]}
        if cut.reasons:
            status, label = "window_refused", None
        else:
            try:
                p = self.classify(Window(cut.current_a, cut.voltage_v, cut.fs_hz,
                                         self.assets.get(cut.node, self.asset)))
                result["prediction"] = p
                status, label = p["status"], p["label"]
            except Exception as exc:  # noqa: BLE001 — a classifier's failure is one window's, never the monitor's
                result["error"] = f"{type(exc).__name__}: {exc}"
                status, label = "error", None
                log.warning("asset %d window %d: classification failed: %s", cut.node, cut.index, result["error"])
        p = result["prediction"]
        result["verdict"] = self.verdicts.update(cut.node, None if p is None else p["probabilities"],
                                                 cut.start_sample / cut.fs_hz, self.window_s)
        self.stats.window(status, label)
        if self.on_result is not None:
            self.on_result(result)
        return result
