"""The DBC and the codec: every signal's encode → decode round trip, limits, scaling, counter wrap; the numpy
waveform path against cantools frame by frame."""

from __future__ import annotations

import cantools
import numpy as np
import pytest

from monitor.ingest.codec import (
    DBC_PATH,
    NODE_MASK,
    REGIMES,
    VERDICT_MESSAGE,
    VERDICT_STATUS,
    block_layout,
    block_layouts,
    database,
    encode_message,
    frame_id,
    split_id,
    verdict_values,
)
from monitor.ingest.framing import StreamFramer

RNG = np.random.default_rng(7)


@pytest.mark.parametrize("name", sorted(block_layouts()))
def test_waveform_numpy_decode_matches_cantools_frame_by_frame(name):
    layout = block_layouts()[name]
    message = database().get_message_by_name(name)
    data = RNG.integers(0, 256, size=(200, layout.length), dtype=np.uint8)
    channel, counter, first, values = layout.decode(data)
    for j, row in enumerate(data):
        ref = message.decode(row.tobytes(), decode_choices=False, scaling=True)
        assert (channel[j], counter[j], first[j]) == (ref["Channel"], ref["Counter"], ref["FirstSample"])
        np.testing.assert_array_equal(values[j], [ref[f"Sample{k}"] for k in range(layout.samples)])


@pytest.mark.parametrize("name", sorted(block_layouts()))
def test_waveform_numpy_encode_matches_cantools_and_limits(name):
    layout = block_layouts()[name]
    message = database().get_message_by_name(name)
    full = 32768 * layout.scale
    values = RNG.uniform(-full, full, size=(50, layout.samples))
    values[0, :2] = [-full, full - layout.scale]  # both rails exactly
    codes, clipped = layout.codes(values)
    assert clipped == 0
    counter, first = np.arange(50) % 16, (np.arange(50) * layout.samples) % 1024
    payload = layout.encode(2, counter, first, codes)
    for j in range(50):
        ref = {"Channel": 2, "Counter": int(counter[j]), "FirstSample": int(first[j])}
        ref |= {f"Sample{k}": float(codes[j, k]) * layout.scale for k in range(layout.samples)}
        assert payload[j].tobytes() == message.encode(ref, strict=True)
    np.testing.assert_array_equal(layout.decode(payload)[3], codes * layout.scale)
    over, clipped = layout.codes([[full * 2] * layout.samples])
    assert clipped == layout.samples and over.max() == 32767
    with pytest.raises(cantools.database.EncodeError):  # cantools refuses what the DBC's limits exclude
        message.encode({**ref, "Sample0": full * 2}, strict=True)


def test_sensor_adc_codes_survive_the_frames_exactly():
    """A 16-bit ADC at ±100 A / ±1000 V (the sensor model's ranges) sends its codes: decoded samples are equal."""
    step_i, step_v = 200 / 2**16, 2000 / 2**16
    current = RNG.integers(-32768, 32768, size=(310, 3)) * step_i
    voltage = RNG.integers(-32768, 32768, size=(310, 3)) * step_v
    framer = StreamFramer(0, 10000.0)
    frames = [m for m in framer.frames(current, voltage) if split_id(m.arbitration_id)[0] in (0x120, 0x130)]
    got = {}
    for m in frames:
        layout = block_layouts()["EPG_WaveCurrentFD" if split_id(m.arbitration_id)[0] == 0x120 else "EPG_WaveVoltageFD"]
        ch, _, first, vals = layout.decode(np.frombuffer(m.data, dtype=np.uint8)[None])
        got.setdefault(layout.first_channel + int(ch[0]), []).append(vals[0])
    for k in range(6):
        np.testing.assert_array_equal(np.concatenate(got[k]), (current if k < 3 else voltage)[:, k % 3])
    assert framer.clipped == 0


def test_counter_and_first_sample_wrap():
    layout = block_layouts()["EPG_WaveCurrent"]
    framer = StreamFramer(5, 10000.0, channels=0b1, fd=False)
    frames = [m for m in framer.frames(np.zeros(3 * 40)) if split_id(m.arbitration_id)[0] == layout.frame_id]
    _, counter, first, _ = layout.decode(np.stack([np.frombuffer(m.data, dtype=np.uint8) for m in frames]))
    assert counter.tolist() == [k % 16 for k in range(40)]
    assert first.tolist() == [(3 * k) % 1024 for k in range(40)]
    more = framer.frames(np.zeros(3 * 400))
    _, counter, first, _ = layout.decode(np.stack([np.frombuffer(m.data, dtype=np.uint8) for m in more
                                                   if split_id(m.arbitration_id)[0] == layout.frame_id]))
    assert counter[-1] == 439 % 16 and first[-1] == (3 * 439) % 1024  # carried across calls, wrapped


@pytest.mark.parametrize("name,values", [
    ("EPG_MeterCurrent", {"CurrentRmsA": 12.34, "CurrentRmsB": 0.0, "CurrentRmsC": 655.35, "SupplyFrequency": 50.01}),
    ("EPG_MeterVoltage", {"VoltageRmsAB": 380.1, "VoltageRmsBC": 6553.5, "VoltageRmsCA": 0.0}),
    ("EPG_MeterStatus", {"Status": 2, "GearTemperature": -40.5, "OilTemperature": 120.3, "WaveRate": 10000,
                         "WaveChannels": 63}),
    ("EPG_Verdict", {"Regime": 3, "Status": 4, "Probability": 0.996, "Period": 2, "Sequence": 255,
                     "ModelHash": 0xFFFFFFFF}),
])
def test_meter_status_and_verdict_round_trip(name, values):
    msg = encode_message(name, 9, values)
    base, node = split_id(msg.arbitration_id)
    assert node == 9 and base == database().get_message_by_name(name).frame_id
    decoded = database().decode_message(base, msg.data, decode_choices=False)
    for k, v in values.items():
        assert decoded[k] == pytest.approx(v, abs=1e-9)
    with pytest.raises(cantools.database.EncodeError):
        encode_message(name, 9, {**values, next(iter(values)): -1e9})  # below every signal's minimum


def test_verdict_values_from_results():
    prediction = {"label": "periodic", "status": "classified", "probabilities": {"periodic": 0.9, "chaotic": 0.1},
                  "period": 2}
    v = verdict_values({"prediction": prediction}, 300, "fb381e22aa")
    assert (REGIMES[v["Regime"]], VERDICT_STATUS[v["Status"]], v["Period"], v["Sequence"]) == ("periodic",
                                                                                               "classified", 2, 44)
    assert v["ModelHash"] == 0xFB381E22
    msg = encode_message(VERDICT_MESSAGE, 1, v)
    assert database().decode_message(msg.arbitration_id & ~NODE_MASK, msg.data)["Probability"] == pytest.approx(0.9)
    refused = verdict_values({"prediction": None}, 1, "")
    assert VERDICT_STATUS[refused["Status"]] == "window_refused" and refused["Regime"] == 0


def test_node_ids_and_layout_refusal():
    assert frame_id("EPG_WaveCurrentFD", 15) == 0x12F
    with pytest.raises(ValueError, match="node id 16"):
        frame_id("EPG_WaveCurrentFD", 16)
    sample1 = "SG_ Sample1 : 32|16@1- "
    text = DBC_PATH.read_text().replace(sample1 + "(0.0030517578125,0)", sample1 + "(0.005,0)", 1)
    bent = cantools.database.load_string(text, strict=True).get_message_by_name("EPG_WaveCurrent")
    with pytest.raises(ValueError, match="Sample1 is out of the sequence"):
        block_layout(bent, 0)
