"""The REST service against its in-process reference (issue 14): a real ``epg serve`` on loopback, one 1 s window
at 10 kHz with three currents and three line voltages, sent as the binary body, the Open Inference Protocol's
binary tensor extension and the JSON body; 1 and 2 workers.

Run: python3 bench/bench_service.py [--requests 300] [--concurrency 4]  (plain printed figures, no assertions).

For each body: p50/p99 of the round trip from one client sending one request at a time (stdlib http.client on
one kept-alive connection with TCP_NODELAY, as urllib3 sets it: the thinnest client, so the figures are the
server's and the loopback's), beside the p50 of the server-side ``latency_ms`` the answers carry (request
arrival to answer: what the service adds, without the loopback and the scheduling of two processes), then
requests/s from ``--concurrency`` such clients at once (threads, one connection each); the RSS of each server
process after the runs. In the same run, in process: ``classify_window`` on the same window
(the reference) and the JSON body's decode steps (what dominates its extra time). The issue's targets are printed
as ratios of figures measured in this run.
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from urllib.parse import urlencode

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from monitor.classifier import classify_window  # noqa: E402
from monitor.models import DEFAULT_MODEL  # noqa: E402
from monitor.serving import load_served  # noqa: E402
from monitor.window import Window  # noqa: E402
from monitor.wire import decode_json_channels, encode_binary, encode_json  # noqa: E402
from service.oip import encode_tensor, pack  # noqa: E402
from service.schemas import WindowRequest  # noqa: E402
from sim.asset import Asset  # noqa: E402
from sim.params import OperatingPoint  # noqa: E402
from sim.sensor import SensorModel  # noqa: E402
from sim.simulate import SolverOptions, simulate  # noqa: E402


def bench_window() -> Window:
    """A chaotic point (damping 0.02, wear 15 µm) through the sensor model at 50 dB, 16-bit ADC: 1 s at 10 kHz."""
    run = simulate("paper", OperatingPoint(damping_ratio=0.02, wear_um=15.0), duration_s=1.2, transient_s=0.5,
                   options=SolverOptions(sample_rate_hz=20000.0))
    sensor = SensorModel(current_snr_db=50.0, voltage_snr_db=50.0, adc_bits=16)
    sw = sensor.windows(run.i_abc_a, run.v_ll_v, run.fs_hz, np.random.default_rng(0))[0]
    return Window(sw.current_a, sw.voltage_v, sw.fs_hz, Asset.from_preset(run.model.preset))


def requests_for(window: Window) -> dict[str, tuple[str, bytes, dict[str, str]]]:
    """name → (path with query, body, headers) of the three bodies, all at float32 precision."""
    body, params = encode_binary(window, "float32")
    current = np.ascontiguousarray(window.current_a, dtype=np.float32)
    voltage = np.ascontiguousarray(window.voltage_v, dtype=np.float32)
    inputs, chunks = [], []
    for name, datatype, value in (("current_a", "FP32", current), ("voltage_v", "FP32", voltage),
                                  ("fs_hz", "FP64", np.array([window.fs_hz]))):
        entry, raw = encode_tensor(name, datatype, value, binary=True)
        inputs.append(entry)
        chunks.append(raw)
    header = json.dumps({"id": "bench", "parameters": {"preset": "paper"}, "inputs": inputs}).encode()
    oip_body, oip_headers = pack(header, chunks)
    return {"binary": (f"/v1/classify?{urlencode(params)}", body, {"Content-Type": "application/octet-stream"}),
            "OIP binary": ("/v2/models/default/infer", oip_body, oip_headers),
            "JSON": ("/v1/classify", encode_json(window, "float32"), {"Content-Type": "application/json"})}


def percentiles_ms(samples_s: list[float]) -> tuple[float, float]:
    a = np.asarray(samples_s) * 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def timed(fn, n: int) -> list[float]:
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


class Served:
    """``python3 -m epg serve`` on a free loopback port, access log off (a line per request is not the service)."""

    def __init__(self, workers: int):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        env = {**os.environ, "PYTHONPATH": str(ROOT), "EPG_ACCESS_LOG": "false", "EPG_LOG_LEVEL": "warning"}
        self.proc = subprocess.Popen([sys.executable, "-m", "epg", "serve", "--port", str(self.port), "--workers",
                                      str(workers)], cwd=ROOT, env=env)
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:
            try:
                c = http.client.HTTPConnection("127.0.0.1", self.port, timeout=2)
                c.request("GET", "/v2/health/ready")
                if c.getresponse().status == 200:
                    return
            except OSError:
                time.sleep(0.3)
        raise RuntimeError("epg serve did not become ready")

    def rss_mib(self) -> list[float]:
        """Resident memory of the server process and each of its descendants, in MiB."""
        pids, out = [self.proc.pid], []
        while pids:
            pid = pids.pop(0)
            try:
                status = Path(f"/proc/{pid}/status").read_text()
                kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
            except OSError:
                continue
            out.append(next(int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS:")) / 1024)
            pids += [int(k) for k in kids]
        return out

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=60)


def connect(port: int) -> http.client.HTTPConnection:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    conn.connect()
    conn.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return conn


def post(conn: http.client.HTTPConnection, path: str, body: bytes, headers: dict[str, str]) -> bytes:
    conn.request("POST", path, body=body, headers=headers)
    r = conn.getresponse()
    data = r.read()
    if r.status != 200:
        raise RuntimeError(f"{path}: {r.status} {data[:300]!r}")
    return data


def server_latency_ms(data: bytes, oip: bool) -> float:
    """The answer's server-side latency (an OIP response, JSON outputs here, carries it in its parameters)."""
    answer = json.loads(data)
    return answer["parameters"]["latency_ms"] if oip else answer["latency_ms"]


def throughput(port: int, request: tuple[str, bytes, dict[str, str]], clients: int, per_client: int) -> float:
    """Requests/s from ``clients`` threads, each on its own connection."""
    barrier = threading.Barrier(clients + 1)

    def loop() -> None:
        conn = connect(port)
        post(conn, *request)
        barrier.wait()
        for _ in range(per_client):
            post(conn, *request)

    threads = [threading.Thread(target=loop) for _ in range(clients)]
    for t in threads:
        t.start()
    barrier.wait()
    t0 = time.perf_counter()
    for t in threads:
        t.join()
    return clients * per_client / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=300, help="sequential requests per body (300)")
    ap.add_argument("--concurrency", type=int, default=4, help="concurrent clients for requests/s (4)")
    args = ap.parse_args()
    served = load_served(DEFAULT_MODEL)
    window = bench_window()
    reqs = requests_for(window)
    for _ in range(20):
        classify_window(served.model, window)
    ref = percentiles_ms(timed(lambda: classify_window(served.model, window), args.requests))
    json_body = reqs["JSON"][1]
    parse = percentiles_ms(timed(lambda: WindowRequest.model_validate_json(json_body), 30))
    req = WindowRequest.model_validate_json(json_body)
    arrays = percentiles_ms(timed(lambda: decode_json_channels(req.current_a, req.voltage_v), 30))
    print(f"window: {window.n_samples} samples at {window.fs_hz:g} Hz, 3 currents + 3 voltages; load: "
          f"{os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores")
    print(f"in-process classify_window: p50 {ref[0]:.2f} ms, p99 {ref[1]:.2f} ms (the reference)")
    print(f"in-process JSON decode of the {len(json_body) / 1e6:.2f} MB body: pydantic validate_json p50 "
          f"{parse[0]:.2f} ms, lists -> arrays p50 {arrays[0]:.2f} ms")
    rows = []
    for workers in (1, 2):
        server = Served(workers)
        try:
            floor = connect(server.port)

            def live(c=floor) -> None:
                c.request("GET", "/v2/health/live")
                c.getresponse().read()

            timed(live, 20)
            print(f"{workers} worker(s), GET /v2/health/live (the HTTP floor): p50 "
                  f"{percentiles_ms(timed(live, args.requests))[0]:.2f} ms")
            for name, request in reqs.items():
                conn = connect(server.port)
                for _ in range(20):
                    post(conn, *request)
                answers: list[bytes] = []
                p50, p99 = percentiles_ms(timed(lambda r=request, c=conn, a=answers: a.append(post(c, *r)),
                                                args.requests))
                inside = float(np.median([server_latency_ms(a, name.startswith("OIP")) for a in answers]))
                rps = throughput(server.port, request, args.concurrency, max(args.requests // args.concurrency, 10))
                rows.append((workers, name, p50, p99, rps))
                print(f"{workers} worker(s), {name:10s}: p50 {p50:6.2f} ms  p99 {p99:6.2f} ms  (server-side p50 "
                      f"{inside:5.2f} ms)  {rps:6.1f} req/s ({args.concurrency} clients)", flush=True)
            rss = server.rss_mib()
            print(f"{workers} worker(s): RSS {' + '.join(f'{r:.0f}' for r in rss)} MiB (the server process"
                  f"{', then its children' if len(rss) > 1 else ''})")
        finally:
            server.stop()
    print("\ntargets, as ratios in this run:")
    inproc_rps = 2 / (ref[0] / 1e3)
    for workers, name, p50, p99, rps in rows:
        line = f"  {workers} worker(s), {name:10s}: p50 - in-process p50 = {p50 - ref[0]:+.2f} ms; p99/p50 = " \
               f"{p99 / p50:.2f}"
        if workers == 2:
            line += f"; req/s / (2 / in-process p50) = {rps / inproc_rps:.2f}"
        print(line)
    print("  (targets: binary p50 - in-process <= +1 ms; p99/p50 <= 3; 2 workers >= 0.7; JSON p50 - in-process "
          "<= +15 ms)")


if __name__ == "__main__":
    main()
