"""How a chunk of an episode crosses to its log writer (:mod:`mip_mj.logs.log_process`): the
fields a chunk carries, packed field by field into one float64 block (:func:`pack`) in a slot of
memory shared with the writer (:class:`Ring`) and unpacked there into a piece of the episode's
trajectory (:func:`unpack`), exactly (tested)."""

from __future__ import annotations

import dataclasses
import mmap
import os

import numpy as np

from mip_mj.sim.trajectory import Trajectory

#: What a chunk carries to the writer, in this order (the Trajectory arrays its sinks read).
FIELDS = ("t", "state", "reference", "u_cmd", "u", "disturbance", "signals", "qpos")
#: The same with ``measured``, for logs that record the estimate (``LogProcess(estimate=True)``);
#: without it the writer's chunks hold the state as ``measured``, as the run's do then.
ESTIMATE_FIELDS = (*FIELDS, "measured")
SLOTS = 16  # chunks in flight: the writer may fall 16 simulated seconds behind before the run waits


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
    """:data:`SLOTS` chunk-sized slots of memory shared with the writer: a memfd, made here
    (:attr:`fd`, for the run to hand on and close) or given (the writer's, mapped): the run
    packs a chunk into the next free slot and sends the writer only where it is; the writer
    gives the slot back once its sinks are done with it. The run waits only when every slot
    is in flight (the writer :data:`SLOTS` seconds behind)."""

    def __init__(self, width: int, rows: int, slots: int = SLOTS, fd: int | None = None) -> None:
        self.width, self.rows, self.slots = width, rows, slots
        size = slots * rows * width * 8
        self.fd = os.memfd_create("mip-mj-log-ring") if fd is None else fd
        if fd is None:
            os.ftruncate(self.fd, size)
        self.mem = mmap.mmap(self.fd, size)

    def view(self, slot: int, n: int) -> np.ndarray:
        """The room of ``slot`` for a chunk of ``n`` samples (n × width values)."""
        return np.frombuffer(self.mem, np.float64, count=n * self.width, offset=slot * self.rows * self.width * 8)
