"""Resumable point jobs (sweeps, datasets): a folder of finished points, computed by a pool of processes, in this
process or on a Dask cluster, and written here as each completes.

A job is a list of *chains*: tasks computed in order, each started from the array its predecessor carries on (a
sweep's continued branch passes its end state); independent points are chains of one. A finished point is
written atomically as ``<key>.npz`` (its arrays, if it has any) and then ``<key>.json`` (its record), so a
``.json`` means the point is done and whole. A rerun skips finished points and resumes each chain from its last
finished one. Workers only compute and this process writes, so a cluster needs no shared file system. Ctrl-C,
SIGTERM (which the ``epg`` face turns into KeyboardInterrupt) or a failing point stops the workers at once; what
is on disk stays for the rerun.
"""

from __future__ import annotations

import json
import shutil
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from functools import partial
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from sim.params import ParameterError
from sim.records import atomic_write

#: ``compute(task, start) -> (record, arrays)``: ``start`` is the array the chain's previous point carried (None
#: for a chain's first point, after a failed point, or for independent points); a failed point has no arrays.
Compute = Callable[[Any, "np.ndarray | None"], tuple[dict, dict[str, np.ndarray]]]

MAX_WORKERS = 256


def check_workers(workers: int) -> int:
    if not 1 <= workers <= MAX_WORKERS:
        raise ParameterError(f"workers = {workers} must be in [1, {MAX_WORKERS}]")
    return workers


def claim(path: Path, description: dict, *, what: str, compare: Sequence[str] | None = None,
          indent: int | None = None) -> None:
    """Describe a new job in ``path`` (JSON), or refuse the folder if ``path`` describes another job: the stored
    description must equal this one (``compare``: only these keys of it)."""
    new = json.loads(json.dumps(description, default=float))
    if path.exists():
        stored = json.loads(path.read_text())
        same = stored == new if compare is None else all(stored.get(k) == new.get(k) for k in compare)
        if not same:
            raise ParameterError(f"{path.parent} holds a different {what} (see {path}); choose another --out")
        return
    atomic_write(path, lambda f: json.dump(new, f, indent=indent), binary=False)


def done(folder: Path, key: str) -> bool:
    return (folder / f"{key}.json").exists()


def store(folder: Path, key: str, record: dict, arrays: dict[str, np.ndarray]) -> None:
    """Arrays first, record last, each atomically: a point counts as done once its ``.json`` exists, and then its
    data are whole."""
    if arrays:
        atomic_write(folder / f"{key}.npz", lambda f: np.savez(f, **arrays), binary=True)
    atomic_write(folder / f"{key}.json", lambda f: json.dump(record, f, default=float), binary=False)


def remove_temporaries(folder: Path, names: Sequence[str] | None = None) -> None:
    """Temp files of a killed run (:func:`sim.records.atomic_write`'s ``.<name>.*``, of these ``names`` or of any
    file), never renamed into place and so never read, go before a new run starts."""
    for tmp in [p for name in names for p in folder.glob(f".{name}.*")] if names else list(folder.glob(".*")):
        shutil.rmtree(tmp) if tmp.is_dir() else tmp.unlink()


def run(compute: Compute, chains: Sequence[Sequence[Any]], folder: Path, *, workers: int = 2,
        scheduler: str | None = None, carry: str | None = None) -> Iterator[tuple[Any, dict]]:
    """Compute and store every unfinished task of ``chains`` (tasks with a ``key``), yielding ``(task, record)``
    as each point is stored. ``carry``: the name of the array a point passes on to the next of its chain.

    Backends: this process (``workers`` = 1), a pool of ``workers`` spawned processes, or the Dask scheduler at
    ``scheduler``. The points' values do not depend on which, nor on the order in which points finish.
    """
    check_workers(workers)
    remove_temporaries(folder)

    def head(chain: Sequence[Any], pos: int, start: np.ndarray | None) -> tuple[int, np.ndarray | None] | None:
        """The chain's first unfinished task from ``pos`` on, with its start (finished ones pass on theirs)."""
        while pos < len(chain) and done(folder, chain[pos].key):
            start = _carried(folder, chain[pos].key, carry)
            pos += 1
        return (pos, start) if pos < len(chain) else None

    backend = _Dask(scheduler) if scheduler is not None else _Inline() if workers == 1 else _Pool(workers)
    try:
        for c, chain in enumerate(chains):
            if (nxt := head(chain, 0, None)) is not None:
                backend.submit((c, nxt[0]), compute, chain[nxt[0]], nxt[1])
        for (c, pos), (record, arrays) in backend.results():
            task = chains[c][pos]
            store(folder, task.key, record, arrays)
            yield task, record
            if (nxt := head(chains[c], pos + 1, arrays.get(carry) if carry else None)) is not None:
                backend.submit((c, nxt[0]), compute, chains[c][nxt[0]], nxt[1])
    except BaseException:  # also the generator's close when its reader stops early
        backend.stop()
        raise
    backend.close()


def run_points(compute: Callable[[Any], tuple[dict, dict[str, np.ndarray]]], tasks: Sequence[Any], folder: Path,
               **kw) -> Iterator[tuple[Any, dict]]:
    """:func:`run` for independent points: ``compute(task)``, each task a chain of one."""
    return run(partial(_alone, compute), [[t] for t in tasks], folder, **kw)


def _alone(compute: Callable, task: Any, start: None) -> tuple[dict, dict[str, np.ndarray]]:
    return compute(task)


def _carried(folder: Path, key: str, carry: str | None) -> np.ndarray | None:
    """What a finished point passes on: its ``carry`` array, None if it has none (it failed)."""
    path = folder / f"{key}.npz"
    if carry is None or not path.exists():
        return None
    with np.load(path) as z:
        return z[carry]


class _Inline:
    """One worker: compute in this process, one task at a time, in the order submitted."""

    def __init__(self) -> None:
        self._queue: deque = deque()

    def submit(self, tag: Any, fn: Callable, *args: Any) -> None:
        self._queue.append((tag, fn, args))

    def results(self) -> Iterator[tuple[Any, Any]]:
        while self._queue:
            tag, fn, args = self._queue.popleft()
            yield tag, fn(*args)

    def stop(self) -> None:
        self._queue.clear()

    close = stop


class _Pool:
    """Spawned processes (numba and BLAS state are not forked), results as they complete."""

    def __init__(self, workers: int) -> None:
        self._pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"))
        self._running: dict = {}

    def submit(self, tag: Any, fn: Callable, *args: Any) -> None:
        self._running[self._pool.submit(fn, *args)] = tag

    def results(self) -> Iterator[tuple[Any, Any]]:
        while self._running:
            finished, _ = wait(self._running, return_when=FIRST_COMPLETED)
            for future in finished:
                yield self._running.pop(future), future.result()  # a worker's exception surfaces here

    def stop(self) -> None:
        """Stop the workers now rather than leave them computing as orphans."""
        for proc in list((getattr(self._pool, "_processes", None) or {}).values()):
            proc.terminate()
        self._pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        self._pool.shutdown()


class _Dask:
    """A Dask distributed scheduler: tasks go to its workers, results come back here as they complete."""

    def __init__(self, address: str) -> None:
        from dask.distributed import Client, as_completed

        try:
            self._client = Client(address, timeout=10)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError(f"cannot connect to the Dask scheduler at {address!r}: {exc}") from None
        self._finished = as_completed(loop=self._client.loop)
        self._tags: dict = {}

    def submit(self, tag: Any, fn: Callable, *args: Any) -> None:
        future = self._client.submit(fn, *args, pure=False)
        self._tags[future] = tag
        self._finished.add(future)

    def results(self) -> Iterator[tuple[Any, Any]]:
        for future in self._finished:
            value = future.result()
            yield self._tags.pop(future), value
            future.release()

    def stop(self) -> None:
        self._client.close()

    close = stop
