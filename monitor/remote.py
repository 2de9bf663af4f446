"""The REST service's client: a window sent as a binary body (:mod:`monitor.wire`), the service's answer back.

``epg classify --service URL`` and the CAN monitor's ``--service`` classify through it; it needs no part of
``service`` (the layers point down), only the wire form and the URL.
"""

from __future__ import annotations

import socket

import httpx

from monitor.window import Window
from monitor.wire import BINARY_TYPE, encode_binary


class RemoteError(Exception):
    """The service refused a window (``status`` its HTTP status, the message its reason) or could not be
    reached (``status`` None)."""

    def __init__(self, message: str, status: int | None = None):
        super().__init__(message)
        self.status = status


class RemoteClassifier:
    """Classify windows through an ``epg serve`` at ``url`` (``http://host:port``), one connection kept open."""

    def __init__(self, url: str, *, timeout_s: float = 30.0):
        self.url = url.rstrip("/")
        # TCP_NODELAY, as urllib3 sets it: a body sent after its headers is not held back for the server's ACK
        transport = httpx.HTTPTransport(socket_options=[(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)])
        self._client = httpx.Client(base_url=self.url, timeout=timeout_s, transport=transport)

    def classify(self, window: Window) -> dict:
        """The service's answer for ``window`` (:func:`monitor.serving.answer`'s dict), at the window's own rate
        (the service decimates as ``epg classify`` does) and for the window's asset."""
        body, params = encode_binary(window)
        try:
            r = self._client.post("/v1/classify", content=body, params=params,
                                  headers={"Content-Type": BINARY_TYPE})
        except httpx.HTTPError as exc:
            raise RemoteError(f"cannot reach the service at {self.url}: {exc}") from None
        if r.status_code != 200:
            raise RemoteError(f"the service at {self.url} answered {r.status_code}: {_reason(r)}", r.status_code)
        return r.json()

    def close(self) -> None:
        self._client.close()

    def __enter__(self) -> RemoteClassifier:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _reason(r: httpx.Response) -> str:
    """The service's error body in one line: FastAPI's ``detail`` (a string or the validation errors' list)."""
    try:
        detail = r.json().get("detail", r.text)
    except ValueError:
        return r.text[:500]
    if isinstance(detail, list):
        return "; ".join(f"{'.'.join(str(x) for x in d.get('loc', []))}: {d.get('msg')}" for d in detail)
    return str(detail)
