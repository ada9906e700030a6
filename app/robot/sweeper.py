"""A helper process that runs the path sweeps of a big planning grid.

scipy's Dijkstra holds the interpreter lock for the whole sweep: on a million-cell grid
that is a few hundred milliseconds in which no other thread of the service runs, the
control loop's included, even when the sweep was started on a worker thread (the API's
plan-ahead before a 201). A :class:`SweepWorker` moves the sweeps of one grid into a child
process (``spawn``: no fork of a threaded service) that builds its own copy of the graph
from the free cells; the caller sends a start and a reach and waits on a pipe, which
releases the lock, and reads the result out of shared memory. Grids with fewer than
``WORKER_MIN_NODES`` free cells sweep in-process: a few milliseconds, not worth a process.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import threading
import weakref
from multiprocessing import shared_memory
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Free cells from which a grid's sweeps go to a :class:`SweepWorker`.
WORKER_MIN_NODES = 200_000


def _serve(
    conn: Connection,
    free: NDArray[np.bool_],
    resolution_m: float,
    neighbourhood: int,
    names: tuple[str, str],
) -> None:
    """The child: build the graph, then answer (node, limit) requests until told to stop."""
    from scipy.sparse.csgraph import dijkstra

    from app.robot.map import GridMap

    grid = GridMap(np.zeros_like(free), resolution_m, free=free, neighbourhood=neighbourhood)
    grid._build_graph()
    dist_shm = shared_memory.SharedMemory(name=names[0])
    pred_shm = shared_memory.SharedMemory(name=names[1])
    n = grid._graph.shape[0]
    dist_out = np.ndarray((n,), dtype=np.float64, buffer=dist_shm.buf)
    pred_out = np.ndarray((n,), dtype=np.int32, buffer=pred_shm.buf)
    conn.send("ready")
    try:
        while True:
            msg = conn.recv()
            if msg is None:
                break
            node, limit = msg
            dist, pred = dijkstra(
                grid._graph, directed=True, indices=node, return_predecessors=True, limit=limit
            )
            dist_out[:] = dist
            pred_out[:] = pred
            conn.send("done")
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        del dist_out, pred_out
        dist_shm.close()
        pred_shm.close()


def _shutdown(conn: Connection, proc: Any, shms: tuple[shared_memory.SharedMemory, ...]) -> None:
    with contextlib.suppress(OSError, ValueError):
        conn.send(None)
    proc.join(timeout=2.0)
    if proc.is_alive():
        proc.terminate()
        proc.join(timeout=2.0)
    conn.close()
    for shm in shms:
        shm.close()
        shm.unlink()


class SweepWorker:
    """Runs ``dijkstra`` for one grid (``free`` cells, resolution, neighbourhood) in a child
    process; :meth:`sweep` blocks the calling thread only, never the others."""

    def __init__(self, free: NDArray[np.bool_], resolution_m: float, neighbourhood: int) -> None:
        n = int(np.count_nonzero(free))
        self.nodes = n
        ctx = mp.get_context("spawn")
        self._dist = shared_memory.SharedMemory(create=True, size=max(8, n * 8))
        self._pred = shared_memory.SharedMemory(create=True, size=max(4, n * 4))
        self._conn, child = ctx.Pipe()
        names = (self._dist.name, self._pred.name)
        self._proc = ctx.Process(
            target=_serve,
            args=(child, np.ascontiguousarray(free), resolution_m, neighbourhood, names),
            daemon=True,
            name="abbra-sweeper",
        )
        self._proc.start()
        child.close()
        self._ready = False
        self._lock = threading.Lock()
        self._closer = weakref.finalize(
            self, _shutdown, self._conn, self._proc, (self._dist, self._pred)
        )

    def wait_ready(self) -> None:
        """Block until the child has built its graph (the caller's lock is released)."""
        with self._lock:
            self._wait_ready()

    def _wait_ready(self) -> None:
        if not self._ready:
            if self._conn.recv() != "ready":
                raise RuntimeError("sweep worker: did not start")
            self._ready = True

    def sweep(
        self, node: int, limit_m: float = math.inf
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """(distances, predecessors) over the graph's nodes from ``node``, like scipy's."""
        with self._lock:
            self._wait_ready()
            self._conn.send((node, limit_m))
            if self._conn.recv() != "done":
                raise RuntimeError("sweep worker: bad answer")
            dist = np.ndarray((self.nodes,), dtype=np.float64, buffer=self._dist.buf).copy()
            pred = np.ndarray((self.nodes,), dtype=np.int32, buffer=self._pred.buf).copy()
        return dist, pred

    def close(self) -> None:
        """Stop the process and free the shared memory (also done when collected)."""
        self._closer()
