"""What the service adds to a classification, server-side, without HTTP, the loopback or a second process: the
binary ``POST /v1/classify`` of one 1 s window at 10 kHz (three currents, three voltages) called through the app's
ASGI interface in process, its time split into ``classify_window`` (timed inside the route) and the rest (body
receipt, parameters, decoding, the answer, the response, the middleware).

Run: python3 bench/bench_service_asgi.py [--requests 300] [--profile]  (plain printed figures, no assertions;
``--profile`` adds cProfile's 30 costliest functions). On a machine shared with other work the minimum is the
steadier figure; run it from another checkout to compare commits (the window comes from this file's tree).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import urlencode

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from bench_service import bench_window  # noqa: E402

import service.history  # noqa: E402
from monitor.store import db  # noqa: E402
from monitor.wire import encode_binary  # noqa: E402
from service.app import create_app  # noqa: E402
from service.settings import Settings  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=300)
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    body, params = encode_binary(bench_window(), "float32")
    settings = Settings(data_dir=tempfile.mkdtemp(prefix="bench-asgi-"), access_log=False)
    engine = db.engine_for(settings.store_url)
    db.upgrade(engine)
    engine.dispose()
    app = create_app(settings)
    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST", "scheme": "http",
             "path": "/v1/classify", "raw_path": b"/v1/classify", "query_string": urlencode(params).encode(),
             "root_path": "", "headers": [(b"host", b"bench"), (b"content-type", b"application/octet-stream"),
                                          (b"content-length", str(len(body)).encode())],
             "client": ("127.0.0.1", 1), "server": ("127.0.0.1", 80)}
    inside: list[float] = []
    inside_cpu: list[float] = []
    classify = service.history.classify_window

    def timed_classify(model, window):
        t, c = time.perf_counter(), time.thread_time()
        p = classify(model, window)
        inside.append(time.perf_counter() - t)
        inside_cpu.append(time.thread_time() - c)
        return p

    service.history.classify_window = timed_classify

    async def call() -> None:
        messages = [{"type": "http.request", "body": body, "more_body": False}]
        sent: list[dict] = []

        async def receive() -> dict:
            if messages:
                return messages.pop()
            await asyncio.Event().wait()  # no disconnect: the request stays open until answered

        async def send(message: dict) -> None:
            sent.append(message)

        await app(dict(scope), receive, send)
        if sent[0]["status"] != 200:
            raise RuntimeError(f"status {sent[0]['status']}: {sent[1:]}")

    async def run() -> None:
        async with app.router.lifespan_context(app):
            for _ in range(30):
                await call()
            inside.clear()
            inside_cpu.clear()
            total, total_cpu = [], []
            for _ in range(args.requests):
                t, c = time.perf_counter(), time.thread_time()
                await call()
                total.append(time.perf_counter() - t)
                total_cpu.append(time.thread_time() - c)
            a, i = np.array(total) * 1e3, np.array(inside) * 1e3
            rest_cpu = (np.array(total_cpu) - np.array(inside_cpu)) * 1e3
            print(f"{args.requests} requests; load {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores")
            print(f"app call: p50 {np.median(a):.3f} ms, min {a.min():.3f} ms")
            print(f"classify_window inside the route (the reference): p50 {np.median(i):.3f} ms, min {i.min():.3f} ms")
            print(f"the rest (app call - classify_window, per request): p50 {np.median(a - i):.3f} ms, min "
                  f"{(a - i).min():.3f} ms; p50 ratio rest/classify {np.median(a - i) / np.median(i):.2f}")
            print(f"CPU time (the thread's, steadier than the wall on a shared machine): app call p50 "
                  f"{np.median(total_cpu) * 1e3:.3f} ms, classify_window p50 {np.median(inside_cpu) * 1e3:.3f} ms, "
                  f"the rest p50 {np.median(rest_cpu):.3f} ms, min {rest_cpu.min():.3f} ms")
            if args.profile:
                import cProfile
                import pstats

                profile = cProfile.Profile()
                profile.enable()
                for _ in range(args.requests):
                    await call()
                profile.disable()
                pstats.Stats(profile).sort_stats("tottime").print_stats(30)

    asyncio.run(run())


if __name__ == "__main__":
    main()
