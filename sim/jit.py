"""Compiled functions with an on-disk cache keyed on the whole package's source.

numba's own cache checks only the timestamp of the file that defines a function, so a function whose callees
live in another module (the right-hand side calls the mesh's friction; the diagnostics inline the right-hand
side) keeps running stale machine code after those modules change — we met exactly that: the energy balance
failed on a cached ``diagnostics`` that still held an older friction law. Every cached function of ``sim``
therefore goes through :func:`jit`, which keys the cache entry on a digest of all of the package's ``.py``
files (and, for closures, on what they captured by name — a pickled dispatcher carries a per-process uuid, so
numba's closure key would change in every process and nothing would ever be reused).
"""

from __future__ import annotations

import hashlib
import inspect
from collections.abc import Callable
from pathlib import Path

from numba import njit

_PACKAGE = Path(__file__).resolve().parent


def _source_digest() -> str:
    h = hashlib.sha256()
    for source in sorted(_PACKAGE.rglob("*.py")):
        h.update(source.relative_to(_PACKAGE).as_posix().encode())
        h.update(source.read_bytes())
    return h.hexdigest()


SOURCE_DIGEST = _source_digest()


def pin_cache_key(dispatcher, *captured: Callable) -> None:
    """Key ``dispatcher``'s cache on the package digest, its own bytecode and the names of ``captured``."""
    if not hasattr(dispatcher, "_cache"):  # NUMBA_DISABLE_JIT: plain Python, nothing to cache
        return
    h = hashlib.sha256(SOURCE_DIGEST.encode())
    h.update(dispatcher.py_func.__code__.co_code)
    for f in captured:  # by name, and the source of the module that defines each (it may live outside sim)
        py = getattr(f, "py_func", f)
        h.update(f"{py.__module__}.{py.__qualname__}".encode())
        h.update(Path(inspect.getfile(py)).read_bytes())
    digest = h.hexdigest()

    def index_key(sig, codegen):
        return (sig, codegen.magic_tuple(), (digest,))

    dispatcher._cache._index_key = index_key


def jit(func: Callable | None = None, *, captured: tuple[Callable, ...] = (), **options):
    """``numba.njit(cache=True, **options)`` with the cache key pinned as described above."""

    def wrap(f: Callable):
        dispatcher = njit(cache=True, **options)(f)
        pin_cache_key(dispatcher, *captured)
        return dispatcher

    return wrap(func) if func is not None else wrap
