"""Bad input and damaged streams (in-process, frames straight into the ingestion): every bad frame counted and
skipped, every damaged window refused with its reason, every good window kept with exactly its samples."""

from __future__ import annotations

import can
import numpy as np
import pytest
from can_streams import FS, Kept, frames, ingestion, signals, window_samples

from monitor.ingest.codec import NODE_MASK, block_layouts, split_id

N = 10000  # a window: 1 s at 10 kHz


def _run(messages, batch: int = 700):
    kept = Kept()
    ing = ingestion(kept)
    results = []
    for k in range(0, len(messages), batch):
        results += ing.feed(messages[k:k + batch])
    results += ing.flush()
    return ing, results, kept


def _check(results, kept, source: np.ndarray, damaged: tuple[float, float] | None, t_shift: float = 0.0):
    """Classified windows hold exactly the source's samples and none overlaps the damage (s); refused ones do;
    every source sample a full window away from the damage is in some classified window."""
    good = [r for r in results if r["prediction"] is not None]
    assert len(good) == len(kept.windows)
    covered = np.zeros(source.shape[0], dtype=bool)
    for r, w in zip(good, kept.windows, strict=True):
        start = round((r["t_start_s"] - t_shift) * FS)
        got = np.full((N, 6), np.nan)
        got[:, :w.phases.shape[1]] = w.phases
        if w.voltage_v is not None:
            got[:, 3:] = w.voltage_v
        cols = ~np.isnan(got).all(axis=0)
        np.testing.assert_array_equal(got[:, cols], source[start:start + N][:, cols])
        covered[start:start + N] = True
        if damaged:
            assert r["t_start_s"] + 1.0 <= damaged[0] + 1e-9 or r["t_start_s"] >= damaged[1] - 1e-9, r
    for r in results:
        if r["prediction"] is None:
            assert damaged and r["t_start_s"] < damaged[1] and r["t_start_s"] + 1.0 > damaged[0], r
    keep = np.ones(source.shape[0], dtype=bool)
    if damaged:
        keep[max(0, round((damaged[0] - 1.0) * FS)):round((damaged[1] + 1.5) * FS)] = False
    keep[-round(1.5 * FS):] = False  # the stream's last window may be incomplete
    assert covered[keep].all()


def test_clean_stream_every_window_kept():
    data = signals(5.0)
    ing, results, kept = _run(frames(data))
    assert [r["window"] for r in results] == list(range(8)) and not ing.stats.skipped  # 28 samples fill no block
    _check(results, kept, data, None)


def test_classic_phase_a_stream():
    data = signals(3.0)
    ing, results, kept = _run(frames(data, fd=False, six=False, node=4))
    assert len(results) == 5 and all(w.current_a.ndim == 1 and w.voltage_v is None for w in kept.windows)
    _check(results, kept, data, None)


def test_counter_jump_refuses_its_window_only():
    data = signals(6.0)
    messages = frames(data)
    layout = block_layouts()["EPG_WaveCurrentFD"]
    hit = next(j for j, m in enumerate(messages) if m.timestamp > 3.0 and split_id(m.arbitration_id)[0] == 0x120)
    payload = np.frombuffer(messages[hit].data, dtype=np.uint8)[None].copy()
    ch, counter, first, values = layout.decode(payload)
    messages[hit].data = bytearray(layout.encode(int(ch[0]), (counter + 5) % 16, first, layout.codes(values)[0])[0])
    ing, results, kept = _run(messages)
    refused = [r for r in results if r["prediction"] is None]
    assert refused and {c["code"] for r in refused for c in r["refused"]} == {"counter_jump"}
    assert ing.stats.skipped["bad_counter"] == 1
    _check(results, kept, data, (messages[hit].timestamp - 0.0031, messages[hit].timestamp))


def test_two_second_silence():
    data = signals(8.0)
    messages = [m for m in frames(data) if not 3.0 <= m.timestamp < 5.0]
    ing, results, kept = _run(messages)
    refused = [r for r in results if r["prediction"] is None]
    assert refused and all(c["code"] == "gap" for r in refused for c in r["refused"])
    assert len(refused) <= 3  # a bounded number: the windows across the silence, not one per hop inside it
    _check(results, kept, data, (3.0 - 31 / FS, 5.0 - 31 / FS))  # blocks stamped at their last sample


def test_sender_killed_and_restarted():
    """The sender dies at 2.3 s; a new one (counters and sample index from 0) starts at 2.8 s."""
    data = signals(6.0)
    before = frames(data[:23000])
    after = frames(data[28000:], t0_s=2.8)
    ing, results, kept = _run(before + after)
    refused = [r for r in results if r["prediction"] is None]
    assert refused and ing.stats.events["gaps"] == 6  # one per channel
    _check(results, kept, data, (2.3, 2.8))


def test_bad_frames_counted_and_skipped_and_windows_intact():
    data = signals(4.0)
    messages = frames(data)
    rng = np.random.default_rng(1)
    wave = [j for j, m in enumerate(messages) if split_id(m.arbitration_id)[0] in (0x120, 0x130)]
    bad = {
        "error_frame": can.Message(is_error_frame=True, arbitration_id=0x20000080, is_extended_id=True),
        "remote_frame": can.Message(arbitration_id=0x121, is_remote_frame=True, dlc=0, is_extended_id=False),
        "unknown_id": can.Message(arbitration_id=0x7FF, data=b"\x01\x02", is_extended_id=False),
        "wrong_dlc": can.Message(arbitration_id=0x201, data=b"\x01\x02", is_extended_id=False),
        "fd_frame_for_classic": can.Message(arbitration_id=0x201, data=bytes(8), is_fd=True, is_extended_id=False),
        "classic_frame_for_fd": can.Message(arbitration_id=0x121, data=bytes(8), is_extended_id=False),
    }
    out = list(messages)
    for m in bad.values():
        for j in sorted(rng.choice(len(out), 20, replace=False))[::-1]:
            out.insert(j + 1, _copy(m, timestamp=out[j].timestamp))
    dup, nxt = messages[wave[500]], messages[wave[500] + 6]  # a block repeated; the next block of its id stamped late
    assert nxt.arbitration_id == dup.arbitration_id
    out.insert(out.index(dup) + 1, _copy(dup))
    out.insert(out.index(nxt), _copy(nxt, timestamp=nxt.timestamp - 1.0))
    ing, results, kept = _run(out)
    for reason in bad:
        assert ing.stats.skipped[reason] == 20, reason
    assert ing.stats.skipped["duplicate"] == 1 and ing.stats.skipped["out_of_order"] == 1
    assert all(r["prediction"] is not None for r in results)
    _check(results, kept, data, None)


def _copy(m: can.Message, **change) -> can.Message:
    fields = ("timestamp", "arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "is_fd", "dlc")
    return can.Message(**({a: getattr(m, a) for a in fields} | {"data": bytes(m.data)} | change))


def test_other_assets_filtered_and_several_assets_apart():
    a, b = signals(3.0, seed=1), signals(3.0, seed=2)
    messages = sorted(frames(a, node=1) + frames(b, node=7, fd=False, six=False), key=lambda m: m.timestamp)
    kept = Kept()
    ing = ingestion(kept)
    results = ing.feed(messages) + ing.flush()
    assert {r["asset"] for r in results} == {1, 7}
    only = ingestion(Kept(), nodes={7})
    assert {r["asset"] for r in only.feed(messages) + only.flush()} == {7}
    assert only.stats.skipped["other_asset"] > 0


def test_slow_stream_refused_with_the_reason():
    from monitor.ingest.framing import StreamFramer

    data = signals(3.0)[::2]  # 5 kHz
    framer = StreamFramer(1, FS / 2, 0b111111, True)
    ing, results, kept = _run(framer.frames(data[:, :3], data[:, 3:]))
    assert results and not kept.windows
    assert all(r["refused"][0]["code"] == "slow_stream" for r in results)
    assert "5000 Hz, under the model's 10000 Hz" in results[0]["refused"][0]["message"]


def test_rate_change_refuses_the_window_across_it():
    from monitor.ingest.framing import StreamFramer

    data = signals(3.0)
    first = frames(data[:15000])
    fast = StreamFramer(1, 20000.0, 0b111111, True, t0_s=1.5)
    second = fast.frames(np.repeat(data[15000:, :3], 2, axis=0), np.repeat(data[15000:, 3:], 2, axis=0))
    ing, results, kept = _run(first + second)
    assert any(c["code"] == "mixed_rate" for r in results for c in r["refused"])
    assert ing.stats.events["stream_changes"] == 1


@pytest.mark.parametrize("node", [0, NODE_MASK])
def test_unknown_id_flood_at_classic_ceiling(node):
    """8.75 k unknown frames/s for 10 s among a six-channel FD stream: counted, and no good window lost."""
    data = signals(11.0)
    messages = frames(data, node=node)
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.5, 10.5, 87500))
    ids = rng.choice([i for i in range(0x400, 0x800)], t.size)
    flood = [can.Message(timestamp=float(ts), arbitration_id=int(i), data=bytes(8), is_extended_id=False)
             for ts, i in zip(t, ids, strict=True)]
    ing, results, kept = _run(sorted(messages + flood, key=lambda m: m.timestamp), batch=1024)
    assert ing.stats.skipped["unknown_id"] == 87500
    assert all(r["prediction"] is not None for r in results) and len(results) == 20
    _check(results, kept, data, None)


def test_burst_stamped_blocks_line_up_by_arrival():
    """A sender that bursts (every block of a second stamped with one time) still gives aligned channels."""
    data = signals(4.0)
    messages = frames(data)
    for m in messages:
        m.timestamp = float(np.floor(m.timestamp))
    ing, results, kept = _run(messages, batch=1024)
    assert len(results) == 6 and all(r["prediction"] is not None for r in results)
    for r, w in zip(results, kept.windows, strict=True):
        np.testing.assert_array_equal(w.voltage_v, data[r["start_sample"]:r["start_sample"] + N, 3:])
        np.testing.assert_array_equal(w.phases, data[r["start_sample"]:r["start_sample"] + N, :3])


def _stretched(messages, factor: float, pause_at_s: float | None = None, pause_s: float = 0.0):
    """The frames as a player sends a log at 1/``factor`` of its pace, pausing ``pause_s`` (s of its own clock)
    at ``pause_at_s`` of the log's."""
    for m in messages:
        late = pause_s if pause_at_s is not None and m.timestamp >= pause_at_s else 0.0
        m.timestamp = m.timestamp * factor + late
    return messages


def _exact(results, kept, data):
    """The classified windows, each holding exactly the source's samples at its first sample's index."""
    good = [r for r in results if r["prediction"] is not None]
    for r, w in zip(good, kept.windows, strict=True):
        got = window_samples(r, w)
        cols = ~np.isnan(got).all(axis=0)
        np.testing.assert_array_equal(got[:, cols], data[r["start_sample"]:r["start_sample"] + N][:, cols])
    return good


@pytest.mark.parametrize("fd, six", [(True, True), (False, False)])
def test_a_log_played_slowly_pausing_is_read_at_its_own_pace(fd, six):
    """canplayer of a log stretched to 1/5 of its pace, pausing 0.4 s: at the declared rate that pause would be two
    or more lost turns of the block index (a classic block's turn is 0.1 s of signal); at the stream's measured
    pace it is a pause, and every window is kept with exactly its samples."""
    data = signals(5.0)
    ing, results, kept = _run(_stretched(frames(data, fd=fd, six=six), 5.0, pause_at_s=2.2, pause_s=0.4))
    assert not ing.stats.events.get("gaps") and all(r["prediction"] is not None for r in results), results
    assert len(_exact(results, kept, data)) == 8


def test_a_loss_in_a_slowly_played_log_is_counted_at_its_pace():
    """The same slow player losing 0.7 s of the log's frames (3.5 s of its clock): the windows across it are
    refused for a gap of the samples lost, counted at the stream's pace, and the others keep their samples."""
    data = signals(6.0)
    messages = _stretched([m for m in frames(data) if not 3.0 <= m.timestamp < 3.7], 5.0)
    ing, results, kept = _run(messages)
    refused = [r for r in results if r["prediction"] is None]
    assert refused and {c["code"] for r in refused for c in r["refused"]} == {"gap"}
    lost = {int(c["message"].split(": ")[1].split()[0]) for r in refused for c in r["refused"]}
    assert lost and all(abs(n - 0.7 * FS) < 31 for n in lost), lost  # 0.7 s, to the block (31 samples)
    _exact(results, kept, data)


@pytest.mark.parametrize("fd, six", [(True, True), (False, False)])
@pytest.mark.parametrize("pause_s", [1.9, 7.3])
def test_a_sender_whose_clock_slips_is_read_as_paused(fd, six, pause_s):
    """A real-time sender that waits for its solver and lets its clock slip (``epg sensor``): counters and
    indices go on where they stopped after a silence of ``pause_s``, longer than a turn of the index takes to come
    back with the counter (1024 blocks: 1.6 s of FD blocks, 0.3 s of classic ones at 10 kHz). Read as lost whole
    turns of the index at the stream's pace, the 0.87 s slip of a live ``epg demo`` (its pace 20 kHz at --speed 2)
    refused two windows for 17408 "missing" samples and put every later window 1.7 s late against the scenario's
    clock. A loss leaves counter and index both going on only when it is a multiple of 1024 blocks, so this is a
    pause: every window kept with exactly its samples."""
    data = signals(6.0)
    messages = frames(data, fd=fd, six=six)
    for m in messages:
        m.timestamp += pause_s if m.timestamp >= 2.3 else 0.0
    ing, results, kept = _run(messages)
    assert not ing.stats.events.get("gaps") and all(r["prediction"] is not None for r in results), results
    assert ing.stats.events["pauses"] == (6 if six else 1)  # one a channel
    assert len(_exact(results, kept, data)) == len(results) == (10 if fd else 11)
