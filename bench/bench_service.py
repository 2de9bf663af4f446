"""The REST service against its in-process reference (issue 14): a real ``epg serve`` on loopback, one 1 s window
at 10 kHz with three currents and three line voltages, sent as the binary body, the Open Inference Protocol's
binary tensor extension and the JSON body; 1 and 2 workers.

Run: python3 bench/bench_service.py [--requests 300] [--concurrency 4] [--duration 10] [--baseline TREE]
(plain printed figures, no assertions). ``--baseline TREE`` also serves from another checkout (e.g. a clone of
the commit before a change) in the same run, so that before and after are measured side by side.

For each body: p50/p99 of the round trip from one client sending one request at a time (stdlib http.client on
one kept-alive connection with TCP_NODELAY, as urllib3 sets it), beside the p50 of the server-side ``latency_ms``
the answers carry (request arrival to answer: what the service adds, without the loopback and the scheduling of
two processes); then ``wrk`` (Debian's package: a C load generator on epoll, a few percent of a core where Python
client threads took a core of their own from the two the workers share) with one connection (its p50/p99) and
with ``--concurrency`` connections (requests/s), its own CPU time and the server's, read from the kernel, beside
each figure, and per request; the RSS of each server process after the runs. In the same run, in process:
``classify_window`` on the same window (the reference), the same in two processes at once (what two cores give
two workers before any HTTP: the ceiling of the 2-worker target on this machine) and the JSON body's decode steps
(what dominates its extra time). The issue's targets are printed as ratios of figures measured in this run.
"""

from __future__ import annotations

import argparse
import http.client
import json
import multiprocessing
import os
import shutil
import socket
import subprocess
import sys
import tempfile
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


#: glibc malloc's thresholds for the floor's process: freed buffers kept, as the service's heap keeps them.
FLOOR_MALLOC_ENV = {"MALLOC_TRIM_THRESHOLD_": str(256 * 2**20), "MALLOC_MMAP_THRESHOLD_": str(32 * 2**20)}
#: The answer :func:`floor_app` gives: as long as the service's answer to the bench window (~2.4 kB).
FLOOR_ANSWER = b'{"answer": "' + b"x" * 2380 + b'"}'


async def floor_app(scope, receive, send) -> None:
    """The HTTP floor: an ASGI app that reads a request's body whole and answers :data:`FLOOR_ANSWER`, served by
    uvicorn as ``epg serve`` serves the service (``Served(floor=True)``), so that its CPU time a request is what
    uvicorn, the loopback and the kernel cost for this body before any of the service's work."""
    if scope["type"] == "lifespan":
        while (await receive())["type"] != "lifespan.shutdown":
            await send({"type": "lifespan.startup.complete"})
        await send({"type": "lifespan.shutdown.complete"})
        return
    more = True
    while more:
        more = (await receive()).get("more_body", False)
    await send({"type": "http.response.start", "status": 200,
                "headers": [(b"content-type", b"application/json"), (b"content-length", b"%d" % len(FLOOR_ANSWER))]})
    await send({"type": "http.response.body", "body": FLOOR_ANSWER})


class Served:
    """``python3 -m epg serve`` from the source tree ``tree`` on a free loopback port, over a store of its own,
    access log and job runner off (a line per request and a polling runner are not the service); ``floor``:
    uvicorn serving :func:`floor_app` instead, with the same workers."""

    def __init__(self, workers: int, tree: Path = ROOT, floor: bool = False):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self.data_dir = tempfile.mkdtemp(prefix="bench-service-")
        env = {**os.environ, "PYTHONPATH": str(tree), "EPG_ACCESS_LOG": "false", "EPG_LOG_LEVEL": "warning",
               "EPG_DATA_DIR": self.data_dir, "EPG_JOB_RUNNER": "false"}
        command = ["-m", "uvicorn", "--app-dir", str(ROOT / "bench"), "bench_service:floor_app", "--no-access-log",
                   "--log-level", "warning"] if floor else ["-m", "epg", "serve"]
        if floor:  # glibc would hand the small heap's freed body buffers back and fault them in again per request
            env.update(FLOOR_MALLOC_ENV)  # (half its CPU under perf): the service's big heap keeps them (no faults)
        self.proc = subprocess.Popen([sys.executable, *command, "--port", str(self.port), "--workers", str(workers)],
                                     cwd=tree, env=env)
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

    def pids(self) -> list[int]:
        """The server process and its descendants (the workers)."""
        pids, out = [self.proc.pid], []
        while pids:
            pid = pids.pop(0)
            try:
                kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
            except OSError:
                continue
            out.append(pid)
            pids += [int(k) for k in kids]
        return out

    def rss_mib(self) -> list[float]:
        """Resident memory of the server process and each of its descendants, in MiB."""
        out = []
        for pid in self.pids():
            try:
                status = Path(f"/proc/{pid}/status").read_text()
            except OSError:
                continue
            out.append(next(int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS:")) / 1024)
        return out

    def cpu_s(self) -> float:
        """CPU time (user + system) the server's processes have used so far, in s."""
        total = 0
        for pid in self.pids():
            try:
                fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            total += int(fields[11]) + int(fields[12])  # utime, stime (clock ticks)
        return total / os.sysconf("SC_CLK_TCK")

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=60)
        shutil.rmtree(self.data_dir, ignore_errors=True)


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


WRK_SCRIPT = """
local f = assert(io.open(os.getenv("EPG_BENCH_BODY"), "rb"))
wrk.method = "POST"
wrk.body = f:read("*a")
f:close()
for name, value in string.gmatch(os.getenv("EPG_BENCH_HEADERS"), "([^\\n:]+): ([^\\n]+)") do
  wrk.headers[name] = value
end
done = function(summary, latency, requests)
  local e = summary.errors
  io.write(string.format("EPG %d %d %.1f %.1f %d\\n", summary.requests, summary.duration, latency:percentile(50),
                         latency:percentile(99), e.connect + e.read + e.write + e.status + e.timeout))
end
"""


def wrk(port: int, request: tuple[str, bytes, dict[str, str]], connections: int, duration_s: float,
        server: Served) -> dict[str, float]:
    """``wrk`` with ``connections`` connections on one thread for ``duration_s``: requests/s, p50/p99 in ms, errors
    (non-2xx and socket), and the CPU time of wrk itself and of the server over the run, as shares of one core."""
    path, body, headers = request
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "body").write_bytes(body)
        (Path(tmp) / "post.lua").write_text(WRK_SCRIPT)
        env = {**os.environ, "EPG_BENCH_BODY": str(Path(tmp) / "body"),
               "EPG_BENCH_HEADERS": "\n".join(f"{k}: {v}" for k, v in headers.items())}
        server_before, t0 = server.cpu_s(), time.perf_counter()
        proc = subprocess.Popen(["wrk", "-t1", f"-c{connections}", f"-d{duration_s:g}s", "--timeout", "30s", "-s",
                                 str(Path(tmp) / "post.lua"), f"http://127.0.0.1:{port}{path}"], env=env,
                                stdout=subprocess.PIPE, text=True)
        out = proc.stdout.read()
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall, server_cpu = time.perf_counter() - t0, server.cpu_s() - server_before
    if proc.returncode != 0:
        raise RuntimeError(f"wrk exited {proc.returncode}: {out}")
    n, duration_us, p50_us, p99_us, errors = next(line.split()[1:] for line in out.splitlines()
                                                   if line.startswith("EPG "))
    return {"rps": int(n) / (int(duration_us) / 1e6), "p50": float(p50_us) / 1e3, "p99": float(p99_us) / 1e3,
            "errors": int(errors), "client_core": (usage.ru_utime + usage.ru_stime) / wall,
            "server_cores": server_cpu / wall}


def reference_ms(served, window: Window, n: int) -> tuple[float, float, float]:
    """p50/p99 of ``classify_window`` in process, the reference, and its mean CPU time a call (one thread: it is
    the p50's when the core is the bench's): measured again before each server's runs, so that a ratio compares
    figures taken minutes apart at most on this shared machine."""
    for _ in range(20):
        classify_window(served.model, window)
    cpu0 = time.thread_time()
    p50, p99 = percentiles_ms(timed(lambda: classify_window(served.model, window), n))
    return p50, p99, 1e3 * (time.thread_time() - cpu0) / n


def _classify_loop(window: Window, seconds: float, ready, start, rates) -> None:
    """One process of :func:`parallel_rate`: (calls/s, CPU time a call in s) over ``seconds``."""
    served = load_served(DEFAULT_MODEL)
    for _ in range(20):
        classify_window(served.model, window)
    ready.put(None)
    start.wait()
    n, t0, cpu0 = 0, time.perf_counter(), time.thread_time()
    while time.perf_counter() - t0 < seconds:
        classify_window(served.model, window)
        n += 1
    rates.put((n / (time.perf_counter() - t0), (time.thread_time() - cpu0) / n))


def parallel_rate(window: Window, processes: int, seconds: float) -> tuple[float, float]:
    """``classify_window`` in ``processes`` processes at once for ``seconds``, no HTTP: their calls/s together
    (what that many workers could answer at most while they have the cores) and the CPU time a call in ms (on a
    VM's two vCPUs, the second process's work costs the first some: shared caches and memory, the host's
    scheduling)."""
    ctx = multiprocessing.get_context("spawn")
    ready, start, rates = ctx.Queue(), ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=_classify_loop, args=(window, seconds, ready, start, rates)) for _ in range(processes)]
    for p in procs:
        p.start()
    for _ in procs:
        ready.get(timeout=600)
    start.set()
    results = [rates.get(timeout=600) for _ in procs]
    for p in procs:
        p.join()
    return sum(r for r, _ in results), 1e3 * float(np.mean([c for _, c in results]))


def bench_server(tree: Path, workers: int, reqs: dict, args: argparse.Namespace, ref: tuple[float, ...]) -> list:
    """One server's figures for each body, printed as they come; the rows of the closing table."""
    server = Served(workers, tree)
    rows = []
    try:
        floor = connect(server.port)

        def live(c=floor) -> None:
            c.request("GET", "/v2/health/live")
            c.getresponse().read()

        timed(live, 20)
        print(f"  GET /v2/health/live (the HTTP floor): p50 {percentiles_ms(timed(live, args.requests))[0]:.2f} ms")
        for name, request in reqs.items():
            conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=900)  # a cold tree compiles first
            post(conn, *request)
            conn.close()
            conn = connect(server.port)
            for _ in range(20):
                post(conn, *request)
            answers: list[bytes] = []
            p50, p99 = percentiles_ms(timed(lambda r=request, c=conn, a=answers: a.append(post(c, *r)),
                                            args.requests))
            inside = float(np.median([server_latency_ms(a, name.startswith("OIP")) for a in answers]))
            one = wrk(server.port, request, 1, args.duration, server)
            many = wrk(server.port, request, args.concurrency, args.duration, server)
            rows.append({"tree": tree.name, "workers": workers, "body": name, "ref": ref[0], "p50": p50, "p99": p99,
                         "inside": inside, "wrk1": one, "wrkN": many})
            print(f"  {name:10s}: http.client p50 {p50:6.2f} ms p99 {p99:6.2f} ms (server-side p50 {inside:5.2f} ms); "
                  f"wrk 1 conn p50 {one['p50']:6.2f} ms p99 {one['p99']:6.2f} ms; wrk {args.concurrency} conns "
                  f"{many['rps']:6.1f} req/s ({many['errors']} errors; wrk {100 * many['client_core']:.0f}% of a "
                  f"core, server {many['server_cores']:.2f} cores; CPU a request: server "
                  f"{_cpu_ms(many, 'server_cores'):.2f} ms, wrk {_cpu_ms(many, 'client_core'):.2f} ms)", flush=True)
        rss = server.rss_mib()
        print(f"  RSS {' + '.join(f'{r:.0f}' for r in rss)} MiB (the server process"
              f"{', then its children' if len(rss) > 1 else ''})")
    finally:
        server.stop()
    return rows


def bench_floor(workers: int, request: tuple[str, bytes, dict[str, str]], args: argparse.Namespace) -> dict:
    """wrk with ``--concurrency`` connections against :func:`floor_app` on ``workers`` workers, printed."""
    server = Served(workers, floor=True)
    try:
        many = wrk(server.port, request, args.concurrency, args.duration, server)
    finally:
        server.stop()
    print(f"  the HTTP floor (uvicorn, {workers} worker(s), an app that reads the binary body and answers "
          f"{len(FLOOR_ANSWER)} bytes): wrk {args.concurrency} conns {many['rps']:.1f} req/s; CPU a request: server "
          f"{_cpu_ms(many, 'server_cores'):.2f} ms, wrk {_cpu_ms(many, 'client_core'):.2f} ms", flush=True)
    return many


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=300, help="sequential requests per body (300)")
    ap.add_argument("--concurrency", type=int, default=4, help="wrk's connections for requests/s (4)")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds of each wrk run (10)")
    ap.add_argument("--bodies", default="binary,OIP binary,JSON", help="which bodies, comma-separated (all three)")
    ap.add_argument("--baseline", type=Path, help="also serve from this source tree (a checkout of another commit), "
                                                  "first, in the same run")
    args = ap.parse_args()
    served = load_served(DEFAULT_MODEL)
    window = bench_window()
    every = requests_for(window)
    reqs = {name: every[name] for name in args.bodies.split(",")}
    json_body = every["JSON"][1]
    parse = percentiles_ms(timed(lambda: WindowRequest.model_validate_json(json_body), 30))
    req = WindowRequest.model_validate_json(json_body)
    arrays = percentiles_ms(timed(lambda: decode_json_channels(req.current_a, req.voltage_v), 30))
    print(f"window: {window.n_samples} samples at {window.fs_hz:g} Hz, 3 currents + 3 voltages; {os.cpu_count()} "
          f"cores")
    print(f"in-process JSON decode of the {len(json_body) / 1e6:.2f} MB body: pydantic validate_json p50 "
          f"{parse[0]:.2f} ms, lists -> arrays p50 {arrays[0]:.2f} ms")
    rows = []
    trees = ([args.baseline.resolve()] if args.baseline else []) + [ROOT]
    for tree in trees:
        for workers in (1, 2):
            ref = reference_ms(served, window, args.requests)
            print(f"{tree} ({_commit(tree)}), {workers} worker(s); load {os.getloadavg()[0]:.2f} (1 min); "
                  f"in-process classify_window p50 {ref[0]:.2f} ms, p99 {ref[1]:.2f} ms (the reference)", flush=True)
            if workers > 1:
                rate, parallel_cpu_ms = parallel_rate(window, workers, args.duration)
                print(f"  classify_window in {workers} processes at once, no HTTP: {rate:.1f} calls/s = "
                      f"{rate / (workers / (ref[0] / 1e3)):.2f} x ({workers} / in-process p50), "
                      f"{parallel_cpu_ms:.2f} ms of CPU a call (alone: {ref[2]:.2f} ms)", flush=True)
            rows += bench_server(tree, workers, reqs, args, ref)
    floor = {workers: bench_floor(workers, every["binary"], args) for workers in (1, 2)}
    print(f"\ntargets, as ratios in this run (wrk: {args.concurrency} connections for req/s):")
    print("| tree | workers | body | in-process p50 ms | http.client p50 - in-process ms | wrk 1 conn p50 - in-process "
          "ms | p99/p50 (wrk 1 conn) | req/s | req/s / (workers / in-process p50) | wrk CPU, % of a core | server CPU "
          "a request ms | wrk CPU a request ms |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ideal = r["workers"] / (r["ref"] / 1e3)
        print(f"| {r['tree']} | {r['workers']} | {r['body']} | {r['ref']:.2f} | {r['p50'] - r['ref']:+.2f} | "
              f"{r['wrk1']['p50'] - r['ref']:+.2f} | {r['wrk1']['p99'] / r['wrk1']['p50']:.2f} | "
              f"{r['wrkN']['rps']:.1f} | {r['wrkN']['rps'] / ideal:.2f} | {100 * r['wrkN']['client_core']:.0f} | "
              f"{_cpu_ms(r['wrkN'], 'server_cores'):.2f} | {_cpu_ms(r['wrkN'], 'client_core'):.2f} |")
    print("(targets: binary p50 - in-process <= +1 ms; p99/p50 <= 3; 2 workers >= 0.7; JSON p50 - in-process "
          "<= +15 ms)")
    per_request = parallel_cpu_ms + _cpu_ms(floor[2], "server_cores") + _cpu_ms(floor[2], "client_core")
    print(f"2 workers' ceiling from CPU time, if the 2 cores were the bench's alone: classify_window "
          f"{parallel_cpu_ms:.2f} ms a call (2 processes at once) + the HTTP floor's server "
          f"{_cpu_ms(floor[2], 'server_cores'):.2f} ms + wrk {_cpu_ms(floor[2], 'client_core'):.2f} ms = "
          f"{per_request:.2f} ms a request, before any of the service's own work: at most {2e3 / per_request:.0f} "
          f"req/s = {ref[2] / per_request:.2f} x (2 / in-process CPU a call, {ref[2]:.2f} ms; on a quiet machine "
          f"the p50's)")


def _cpu_ms(run: dict[str, float], key: str) -> float:
    """CPU time a request of a wrk run, in ms: ``key``'s share of a core over the requests/s."""
    return 1e3 * run[key] / run["rps"]


def _commit(tree: Path) -> str:
    out = subprocess.run(["git", "-C", str(tree), "log", "-1", "--format=%h"], capture_output=True, text=True)
    return out.stdout.strip() or "not a git checkout"


if __name__ == "__main__":
    main()
