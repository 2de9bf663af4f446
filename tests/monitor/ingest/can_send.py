"""A meter node for the cross-process test: waits for the monitor's metrics endpoint, sends a log over a python-can
bus at SPEED × its recorded pace (MessageSync), then prints the verdict frames it hears as JSON lines.
Usage: python can_send.py INTERFACE CHANNEL LOG METRICS_PORT EXPECTED_VERDICTS SPEED"""

from __future__ import annotations

import json
import sys
import threading
import time
import urllib.request

import can

from monitor.ingest.codec import NODE_MASK, VERDICT_MESSAGE, database


def main(interface: str, channel: str, log: str, port: int, expected: int, speed: float) -> int:
    deadline = time.monotonic() + 120
    while True:
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=1).read()
            break
        except OSError:
            if time.monotonic() > deadline:
                print("monitor never came up", file=sys.stderr)
                return 1
            time.sleep(0.2)
    verdict = database().get_message_by_name(VERDICT_MESSAGE)
    heard: list[dict] = []
    done = threading.Event()

    def plc() -> None:  # a second node on the bus, reading all the while (its socket would overflow otherwise)
        with can.Bus(interface=interface, channel=channel, fd=True) as bus:
            ready.set()
            end = time.monotonic() + 120
            while len(heard) < expected and time.monotonic() < end and not done.is_set():
                m = bus.recv(timeout=0.5)
                if m is not None and m.arbitration_id & ~NODE_MASK == verdict.frame_id:
                    heard.append({"asset": m.arbitration_id & NODE_MASK,
                                  **verdict.decode(bytes(m.data), decode_choices=True)})

    ready = threading.Event()
    reader_thread = threading.Thread(target=plc)
    reader_thread.start()
    ready.wait(10)
    with can.Bus(interface=interface, channel=channel, fd=True) as bus, can.LogReader(log) as reader:
        for m in can.MessageSync(_slowed(reader, speed)):
            bus.send(m)
    reader_thread.join(60)
    done.set()
    for h in heard:
        print(json.dumps({k: str(v) if not isinstance(v, int | float) else v for k, v in h.items()}))
    return 0 if len(heard) == expected else 2


def _slowed(messages, speed: float):
    for m in messages:
        m.timestamp /= speed
        yield m


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5]), float(sys.argv[6])))
