"""Open Inference Protocol (KServe v2) tensors, with the binary tensor data extension, as pure functions.

A request or response body is a JSON header, optionally followed by the tensors' raw bytes; the header's length
is the ``Inference-Header-Content-Length`` HTTP header, and each binary tensor says its byte count in its
``parameters.binary_data_size``, in the order the tensors are listed. Numbers are little-endian; a ``BYTES``
tensor's elements are each a 4-byte little-endian length and the bytes. The service decodes requests and
encodes responses with these; a client (the bench, the tests) does the reverse with the same functions.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np

HEADER_LENGTH = "Inference-Header-Content-Length"
BINARY_EXTENSION = "binary_tensor_data"
#: Numeric datatypes and their little-endian numpy dtypes (BYTES is handled apart).
DTYPES = {"BOOL": "|b1", "UINT8": "|u1", "UINT16": "<u2", "UINT32": "<u4", "UINT64": "<u8", "INT8": "|i1",
          "INT16": "<i2", "INT32": "<i4", "INT64": "<i8", "FP16": "<f2", "FP32": "<f4", "FP64": "<f8"}


class TensorError(ValueError):
    """A tensor that does not decode; ``name`` is the tensor (or the header) at fault."""

    def __init__(self, name: str, message: str):
        super().__init__(f"{name}: {message}")
        self.name = name
        self.message = message


def split_body(body: bytes, header_length: str | None) -> tuple[bytes, bytes]:
    """(JSON header, binary tensor data) of a body; the whole body is the header when there is no length."""
    if header_length is None:
        return body, b""
    if not header_length.strip().isdigit() or int(header_length) > len(body):
        raise TensorError(HEADER_LENGTH, f"{header_length!r} is not a length within the {len(body)}-byte body")
    n = int(header_length)
    return body[:n], body[n:]


def decode_tensors(inputs: Sequence[dict], binary: bytes) -> dict[str, np.ndarray]:
    """name → array (``BYTES``: an object array of bytes) of every input tensor (dicts with name, shape,
    datatype, parameters, data), the binary ones read in order from ``binary``."""
    out, offset = {}, 0
    for t in inputs:
        name, shape, datatype = t["name"], list(t["shape"]), t["datatype"]
        if any(d < 0 for d in shape):
            raise TensorError(name, f"shape {shape} has a negative dimension")
        count = math.prod(shape)
        size = (t.get("parameters") or {}).get("binary_data_size")
        if size is not None:
            if isinstance(size, bool) or not isinstance(size, int) or not 0 <= size <= len(binary) - offset:
                raise TensorError(name, f"binary_data_size {size!r} does not fit the {len(binary) - offset} binary "
                                        "bytes left")
            flat = _from_bytes(name, datatype, binary[offset:offset + size])
            offset += size
        elif t.get("data") is not None:
            flat = _from_data(name, datatype, t["data"])
        else:
            raise TensorError(name, "neither data nor binary_data_size")
        if flat.size != count:
            raise TensorError(name, f"{flat.size} elements for shape {shape}")
        if name in out:
            raise TensorError(name, "given twice")
        out[name] = flat.reshape(shape)
    if offset != len(binary):
        raise TensorError(HEADER_LENGTH, f"{len(binary) - offset} binary bytes after the last tensor")
    return out


def _from_bytes(name: str, datatype: str, raw: bytes) -> np.ndarray:
    if datatype == "BYTES":
        items, i = [], 0
        while i < len(raw):
            if i + 4 > len(raw):
                raise TensorError(name, "a BYTES element's length is cut off")
            (n,) = struct.unpack_from("<I", raw, i)
            if i + 4 + n > len(raw):
                raise TensorError(name, "a BYTES element is cut off")
            items.append(raw[i + 4:i + 4 + n])
            i += 4 + n
        return np.array(items, dtype=object)
    dtype = _dtype(name, datatype)
    if len(raw) % dtype.itemsize:
        raise TensorError(name, f"{len(raw)} bytes is not a whole number of {datatype} elements")
    return np.frombuffer(raw, dtype=dtype)


def _from_data(name: str, datatype: str, data: list) -> np.ndarray:
    if datatype == "BYTES":
        flat = np.array(data, dtype=object).ravel()
        if not all(isinstance(v, str) for v in flat):
            raise TensorError(name, "BYTES data must be strings")
        return np.array([v.encode() for v in flat], dtype=object)
    dtype = _dtype(name, datatype)
    try:
        return np.asarray(data, dtype=dtype).ravel()
    except (TypeError, ValueError, OverflowError) as exc:
        raise TensorError(name, f"data is not {datatype} numbers of one shape ({exc})") from None


def _dtype(name: str, datatype: str) -> np.dtype:
    if datatype not in DTYPES:
        raise TensorError(name, f"datatype {datatype!r} is not one of {sorted([*DTYPES, 'BYTES'])}")
    return np.dtype(DTYPES[datatype])


def encode_tensor(name: str, datatype: str, value: np.ndarray | Sequence[bytes], *, binary: bool,
                  parameters: dict | None = None) -> tuple[dict, bytes]:
    """(the tensor's header entry, its binary bytes: empty unless ``binary``)."""
    entry: dict = {"name": name, "datatype": datatype, "parameters": dict(parameters or {})}
    if datatype == "BYTES":
        items = [bytes(v) for v in value]
        entry["shape"] = [len(items)]
        raw = b"".join(struct.pack("<I", len(v)) + v for v in items)
        data = [v.decode() for v in items]
    else:
        array = np.asarray(value, dtype=np.dtype(DTYPES[datatype]))
        entry["shape"] = list(array.shape)
        raw, data = (array.tobytes() if binary else b""), (None if binary else array.ravel().tolist())
    if binary:
        entry["parameters"]["binary_data_size"] = len(raw)
        return entry, raw
    entry["data"] = data
    return entry, b""


def pack(header: bytes, chunks: Sequence[bytes]) -> tuple[bytes, dict[str, str]]:
    """(body, HTTP headers) of a JSON header and binary chunks; no extension header when there are none."""
    if not any(chunks):
        return header, {"Content-Type": "application/json"}
    return header + b"".join(chunks), {"Content-Type": "application/octet-stream", HEADER_LENGTH: str(len(header))}
