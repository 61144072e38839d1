"""The log writer's side of :mod:`mip_mj.logs.log_process`: how a chunk is packed into one
float64 block (:func:`pack`, :func:`unpack`), the ring of shared slots it travels in
(:class:`Ring`), and the writer process's loop (:func:`write`), whichever way the writer was
started (forked with the first chunk, or at the command's start: :mod:`mip_mj.logs.early_writer`)."""

from __future__ import annotations

import dataclasses
import json
import mmap
import os
import signal
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

import mujoco
import numpy as np

from mip_mj.errors import StoppedError
from mip_mj.sim.trajectory import Trajectory

#: The signals blocked while a writer is forked and handled by it (SIGINT ignored, SIGTERM: stop).
STOP = (signal.SIGINT, signal.SIGTERM)
SLOTS = 16  # chunks in flight: the writer may fall 16 simulated seconds behind before the run waits
#: What a chunk carries to the writer, in this order (the Trajectory arrays its sinks read).
FIELDS = ("t", "state", "reference", "u_cmd", "u", "disturbance", "signals", "qpos")
#: The same with ``measured``, for logs that record the estimate (``LogProcess(estimate=True)``);
#: without it the writer's chunks hold the state as ``measured``, as the run's do then.
ESTIMATE_FIELDS = (*FIELDS, "measured")
CLOSE = b"close"  # the message that ends the logs (then the result, as JSON)


def _stop(signum: int, _frame: object) -> None:
    raise StoppedError(signal.Signals(signum).name)


def columns_of(traj: Trajectory, fields: tuple[str, ...] = FIELDS) -> dict[str, slice]:
    """Each field's columns in a packed chunk of ``fields`` (:data:`FIELDS` or :data:`ESTIMATE_FIELDS`)."""
    widths = [1 if f == "t" else getattr(traj, f).shape[1] for f in fields]
    at = np.cumsum([0, *widths]).tolist()
    return {f: slice(a, b) for f, a, b in zip(fields, at[:-1], at[1:], strict=True)}


def width(columns: dict[str, slice]) -> int:
    """Values per sample of a packed chunk."""
    return max(c.stop for c in columns.values())


def pack(chunk: Trajectory, columns: dict[str, slice], out: np.ndarray | None = None) -> np.ndarray:
    """A chunk as the writer receives it: the fields of ``columns`` one after the other, each
    its n rows whole (float64, n × columns values; field by field, so each is one contiguous
    copy), into ``out`` when given."""
    n = chunk.n
    block = np.empty(n * width(columns)) if out is None else out
    for f, c in columns.items():
        part = block[n * c.start:n * c.stop]
        part[:] = chunk.t[:n] if f == "t" else getattr(chunk, f)[:n].reshape(-1)
    return block


def unpack(start: int, n: int, block: np.ndarray, template: Trajectory, columns: dict[str, slice]) -> Trajectory:
    """The chunk of ``n`` samples :func:`pack` packed (its first sample is the episode's
    ``start``), as a piece of ``template`` (the episode's trajectory: its records and its other
    arrays), its arrays views of ``block``; ``measured`` is the state where it was not packed."""
    arrays = {f: block[n * c.start:n * c.stop] if f == "t" else block[n * c.start:n * c.stop].reshape(n, -1)
              for f, c in columns.items()}
    arrays.setdefault("measured", arrays["state"])
    return dataclasses.replace(template, **arrays, n=n, start=start)


class Ring:
    """:data:`SLOTS` chunk-sized slots of memory shared with the writer (anonymous and shared,
    made before the fork): the run packs a chunk into the next free slot and sends the writer
    only where it is; the writer gives the slot back once its sinks are done with it. The run
    waits only when every slot is in flight (the writer :data:`SLOTS` seconds behind)."""

    def __init__(self, width: int, rows: int, slots: int = SLOTS, fd: int | None = None) -> None:
        """Anonymous shared memory (made before a fork), or that of the memfd ``fd`` (a prestarted writer's)."""
        self.width, self.rows, self.slots = width, rows, slots
        self.mem = mmap.mmap(-1 if fd is None else fd, slots * rows * width * 8)

    def view(self, slot: int, n: int) -> np.ndarray:
        """The room of ``slot`` for a chunk of ``n`` samples (n × width values)."""
        return np.frombuffer(self.mem, np.float64, count=n * self.width, offset=slot * self.rows * self.width * 8)


def write(make_sinks: Callable[[], Any], model: mujoco.MjModel, traj: Trajectory, columns: dict[str, slice],
           ring: Ring, chunks: Connection, run_end: Connection, freed: Connection, status: Connection) -> None:
    """The writer process: the sinks ``make_sinks()`` fed with every chunk that arrives (packed as ``columns``)."""
    run_end.close()  # only the run may hold its end open: its closing without a result is its death
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the run's to handle
    signal.signal(signal.SIGTERM, _stop)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP)
    try:
        sinks = make_sinks()
        try:
            sinks.open(model, traj)
            status.send(("ready",))
            while True:
                try:
                    head = chunks.recv_bytes()
                    if head.startswith(CLOSE):
                        sinks.close(json.loads(head[len(CLOSE):]))
                        break
                    start, n, slot = (int(v) for v in np.frombuffer(head, np.int64))
                    block = ring.view(slot, n) if slot >= 0 else np.frombuffer(chunks.recv_bytes(), np.float64)
                except (EOFError, OSError):  # the run died (mid-chunk, perhaps): keep what it handed on
                    sinks.orphaned()
                    break
                sinks(unpack(start, n, block, traj, columns))
                if slot >= 0:
                    freed.send_bytes(b"")  # the slot is the run's again
        except BaseException:
            sinks.abort()
            raise
    except BaseException as e:
        status.send((type(e).__name__, getattr(e, "errno", None), getattr(e, "strerror", None), str(e)))
        os._exit(1)  # no clean-up of what the run's process owns (its files, its buffers)
    os._exit(0)
