"""Opening a python-can bus (always through ``can.Bus``) and sending on it: shared by the monitor, the virtual
sensor and the recorder, and light to import (the sensor's and the recorder's start-up stays off the classifier)."""

from __future__ import annotations

import errno
import time
from collections.abc import Callable

import can


def bus_factory(spec: str | None, **kwargs) -> Callable[[], can.BusABC]:
    """A bus opener for ``spec`` = ``INTERFACE:CHANNEL`` (``socketcan:vcan0``, ``virtual:demo``,
    ``udp_multicast:239.74.163.2``) or None: python-can's own configuration (``can.rc``, its config file,
    ``CAN_INTERFACE``/``CAN_CHANNEL``…). Always FD, so that FD frames are seen (and counted where not expected)."""
    config = dict(kwargs)
    if spec:
        interface, _, channel = spec.partition(":")
        config["interface"] = interface
        if channel:
            config["channel"] = channel
    return lambda: can.Bus(fd=True, **config)


def send_retrying(bus: can.BusABC, msg: can.Message, timeout_s: float,
                  on_full: Callable[[], None] | None = None) -> can.CanError | None:
    """Send ``msg``, retried while the interface's queue is full (ENOBUFS, as SocketCAN says it) within
    ``timeout_s``; the error that stopped it, or None when sent. ``on_full`` is called once if the queue was met
    full."""
    deadline = time.monotonic() + timeout_s
    full = False
    while True:
        try:
            bus.send(msg, timeout=timeout_s)
            return None
        except can.CanOperationError as exc:
            if exc.error_code == errno.ENOBUFS:
                if not full and on_full is not None:
                    on_full()
                full = True
                if time.monotonic() < deadline:
                    time.sleep(0.001)
                    continue
            return exc
        except can.CanError as exc:
            return exc
