"""``epg monitor`` on a real SocketCAN vcan0, in a qemu guest with Debian's kernel (tests/system/vcan_vm.py): can-utils'
canplayer replays the sample logs — the two stationary ones and the current ramp ``epg sensor --scenario
ramp-current`` recorded —, cansend injects error, remote, unknown and wrong-length frames; the verdicts must be the
regimes ``epg replay`` gives on the same logs here on the host, window by window, the ramp's score per stretch
against its ground truth must be the host's and hold ``epg evaluate``'s bound, and the counters must count every
injected frame by its reason. Needs qemu and the Debian kernel package (built once into .cache/vcan-vm)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import can
import pytest
import vcan_vm

from monitor.ingest.codec import NODE_MASK, REGIMES, VERDICT_MESSAGE, database
from monitor.ingest.samples import SAMPLES, TRUTHS
from monitor.ingest.scoring import read_timeline

pytestmark = [pytest.mark.system, pytest.mark.slow]

HERE = Path(__file__).resolve().parent
#: cansend frames injected while fd6.log plays, and the reason each is skipped by: node 5 is on no log, node 1
#: streams FD six channels (its frames of the wrong length never reach its windows).
INJECTED = {
    "20000004#0000000000000000": "error_frame",  # CAN_ERR_FLAG | CAN_ERR_CRTL
    "105#R": "remote_frame",
    "121#R": "remote_frame",
    "7FF#DEADBEEF": "unknown_id",
    "1ABCDE05#1122334455667788": "unknown_id",  # an extended id
    "105#0011": "wrong_dlc",
    "101#00112233": "wrong_dlc",
    "121##0" + "00" * 12: "wrong_dlc",
    "205#00": "wrong_dlc",
    "105##0" + "00" * 8: "fd_frame_for_classic",
    "125#0011223344556677": "classic_frame_for_fd",
}
#: canplayer plays the logs at 1/STRETCH of their pace. The monitor's receiving thread shares one emulated CPU with
#: its classifier, which needs seconds per window there: at the recorded pace (4 k frames/s) it lost frames even
#: with a large socket buffer (gaps: every window refused), on this machine under load.
STRETCH = 5.0
#: The current ramp's log streams as node 1, as fd6's first node does: it plays as node RAMP_NODE (free on every
#: log and in INJECTED), so that the one monitor holds the two streams apart, and its truth timeline says so.
RAMP = SAMPLES / "ramp-current.blf"
RAMP_NODE = 4


def _guest_env(run: Path) -> dict[str, str]:
    """The guest processes' environment (and the host replay's): this worktree's code (after guest_site, which
    leaves asammdf out), numba pinned to the generic CPU with its cache in the writable run folder."""
    return {"PATH": f"{Path(sys.executable).parent}:/usr/sbin:/usr/bin:/sbin:/bin",
            "PYTHONPATH": f"{HERE / 'guest_site'}:{vcan_vm.ROOT}",
            "PYTHONDONTWRITEBYTECODE": "1", "MPLBACKEND": "Agg", "NUMBA_CACHE_DIR": str(run / "numba"),
            **vcan_vm.NUMBA_PIN}


def _host_replay(log: Path, env: dict[str, str], truth: Path | None = None) -> dict:
    """``epg replay --json [--truth]`` on the host, with the guest's numba pinning (so it also warms the guest's
    cache); with ``truth``, the score it prints after the summary under the summary's ``"score"``."""
    done = subprocess.run([sys.executable, "-m", "epg", "replay", str(log), "--json",
                           *(["--truth", str(truth)] if truth else [])], cwd=vcan_vm.ROOT,
                          env={**os.environ, **env}, capture_output=True, text=True, timeout=600, check=True)
    summary, end = json.JSONDecoder().raw_decode(done.stdout)
    if truth is not None:
        summary["score"] = json.loads(done.stdout[end:])
    return summary


def _host_warm_up(env: dict[str, str], port: int = 9188) -> None:
    """``epg monitor`` started on the host (a virtual bus) with the guest's numba pinning, and stopped once it
    serves its metrics, i.e. after its warm-up window: the compiled functions its start needs, which a replay's
    windows do not (three phases without voltage), are then in the cache the guest reads. Compiled under
    emulation instead, one of them took minutes."""
    monitor = subprocess.Popen([sys.executable, "-m", "epg", "monitor", "--bus", "virtual:epg-warm-up",
                                "--metrics-port", str(port)], cwd=vcan_vm.ROOT, env={**os.environ, **env},
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 600
        while monitor.poll() is None and time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.2)
        assert monitor.poll() is None, monitor.stderr.read()
    finally:
        monitor.terminate()
        monitor.communicate(timeout=60)


def _to_candump_log(blf: Path, out: Path, node: int | None = None) -> int:
    """``blf`` as candump's .log (python-can's writer) at 1/STRETCH of its pace, its frames sent as ``node``'s if
    given; the frames."""
    with can.LogReader(blf) as reader, can.Logger(out) as writer:
        n = 0
        for m in reader:
            m.timestamp *= STRETCH
            if node is not None:
                m.arbitration_id = m.arbitration_id & ~NODE_MASK | node
            writer.on_message_received(m)
            n += 1
    return n


def _marks(run: Path) -> dict[str, float]:
    return {k: float(v) for k, v in (line.split() for line in (run / "marks").read_text().splitlines())}


def test_monitor_on_a_real_vcan0_gives_the_replay_verdicts_and_counts_bad_frames(image, record_property):
    run = vcan_vm.CACHE / "guest"
    (run / "numba").mkdir(parents=True, exist_ok=True)
    env = _guest_env(run)
    frames = sum(_to_candump_log(SAMPLES / f"{name}.blf", run / f"{name}.log") for name in ("fd6", "classic"))
    frames += _to_candump_log(RAMP, run / "ramp.log", node=RAMP_NODE)
    (run / "ramp.truth.json").write_text(json.dumps({**read_timeline(TRUTHS[RAMP][1]), "node": RAMP_NODE}))
    (run / "inject.txt").write_text("".join(f"{f}\n" for f in INJECTED))
    host = [_host_replay(SAMPLES / f"{name}.blf", env) for name in ("fd6", "classic")]
    ramp = _host_replay(RAMP, env, truth=TRUTHS[RAMP][1])
    _host_warm_up(env)
    total = frames + len(INJECTED)

    guest_env = {**env, "EPG_REPO": str(vcan_vm.ROOT), "EPG_RUN": str(run), "EPG_FRAMES": str(total),
                 "EPG_CAN_SEND_TIMEOUT_S": "0.2"}
    booted = vcan_vm.boot(image, run, (HERE / "vcan_guest.sh").read_text(), guest_env, timeout_s=1800)
    marks = _marks(run)
    timing = {"wall_s": round(booted.wall_s, 1), "boot_s": booted.boot_s, "python_bare_s":
              round(marks["python_bare_done"] - marks["python_bare"], 2),
              "monitor_ready_s": round(marks["monitor_ready"] - marks["monitor_start"], 2),
              "play_s": round(marks["played"] - marks["monitor_ready"], 2),
              "ramp_play_s": round(marks["played"] - marks["ramp"], 2), "heard_s": round(marks["heard"] -
                                                                                    marks["played"], 2)}
    record_property("guest_timing", timing)
    print(f"vcan guest: {timing}")
    assert booted.rc == 0, (booted.output, (run / "monitor.err").read_text())
    assert "monitor exit 130" in booted.output, booted.output  # SIGTERM: the clean stop

    # window by window, the regimes epg replay gives on the same logs, which are each node's label (the sensor's
    # timeline: part 1's logs hold only windows where the label holds)
    truth = {node: read_timeline(path)["stretches"][0]["regime"] for log in (SAMPLES / "fd6.blf", SAMPLES /
             "classic.blf") for node, path in TRUTHS[log].items()}
    expected = {(r["asset"], r["window"]): r for s in host for r in s["results"]}
    assert all(r["prediction"]["label"] == truth[a] for (a, _), r in expected.items()), (truth, expected)
    expected |= {(RAMP_NODE, r["window"]): r for r in ramp["results"]}
    out = [json.loads(line) for line in (run / "monitor.out").read_text().splitlines()]
    got = {(r["asset"], r["window"]): r for r in out if "asset" in r}
    assert sorted(got) == sorted(expected)
    for key, r in expected.items():
        g = got[key]
        assert (g["start_sample"], g["refused"]) == (r["start_sample"], r["refused"]), key
        assert (g["prediction"]["label"], g["prediction"]["status"]) == (r["prediction"]["label"],
                                                                          r["prediction"]["status"]), key

    # the ramp, per stretch against its ground truth: the host's score, window for window, and it holds epg
    # evaluate's bound at the sensor's SNR (the monitor prints it as its last line at the stop)
    score = out[-1]
    assert "score" in score, out[-1]
    record_property("ramp_score", score["score"]["total"])
    print(f"ramp through vcan0: {score['score']['total']}; {score['score']['evaluate']}")
    assert score["score"]["total"] == ramp["score"]["score"]["total"]
    assert score["score"]["evaluate"]["holds"], score["score"]
    assert score["score"]["total"]["covered"] >= 20, score["score"]

    # every frame heard; the injected ones counted by reason on top of what the logs themselves skip
    stats = _last_stats(run / "monitor.err")
    assert stats.startswith(f"frames {total}; "), stats
    skipped = Counter(INJECTED.values())
    for s in (*host, ramp):
        skipped.update(s["skipped"])
    assert "skipped " + ", ".join(f"{k} {v}" for k, v in sorted(skipped.items())) + ";" in stats, stats
    # on the slow link, verdicts met a full queue (python-can's CanOperationError, errno ENOBUFS, from the
    # kernel's qdisc), were retried, and those still not sent were counted; the monitor went on
    events = {k: int(v) for k, v in (item.rsplit(" ", 1) for item in
                                     stats.split("events ")[1].split("; ")[0].split(", "))}
    assert events["send_queue_full"] >= 1 and events["send_failures"] >= 1, stats
    assert events["verdicts_sent"] + events["send_failures"] == len(expected), stats
    assert "verdict not sent: Failed to transmit: No buffer space available" in (run / "monitor.err").read_text()

    # the PLC heard the verdicts sent, each the asset, sequence and regime of a window
    verdict = database().get_message_by_name(VERDICT_MESSAGE)
    with can.LogReader(run / "plc.log") as reader:
        heard = [(m.arbitration_id & NODE_MASK, d["Sequence"], REGIMES[d["Regime"]])
                 for m in reader if (d := verdict.decode(bytes(m.data), decode_choices=False))]
    assert len(heard) == events["verdicts_sent"]
    assert set(heard) <= {(a, w % 256, r["prediction"]["label"]) for (a, w), r in expected.items()}


def _last_stats(err: Path) -> str:
    lines = [line for line in err.read_text().splitlines() if line.startswith("stats: ")]
    assert lines, err.read_text()
    return lines[-1].removeprefix("stats: ")
