"""Figures drawn by a process forked ahead (:class:`FigureProcess`): it imports matplotlib
(≈0.4 s) while the command goes on — a search's own set-up and generations — and draws
what it is later sent, so that the command does not wait for that import at its end. Where
no process can be forked (not Linux, or threads running), the figures are drawn in the
command's own process."""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

from mip_mj.errors import described, rebuilt

#: How long closing waits for the process to end after its last figure, s.
CLOSE_TIMEOUT_S = 10.0


def _serve(conn: Connection, commands_end: Connection) -> None:
    """The process: pyplot imported, then ``fn(*args)`` for each ``(fn, args)`` it receives."""
    commands_end.close()  # the command's end closing (or its death) is the end
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the command's to handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    from mip_mj.plotting import pyplot

    pyplot()
    while True:
        try:
            fn, args = conn.recv()
        except (EOFError, OSError):  # the command is done (or died)
            os._exit(0)
        try:
            conn.send(("value", fn(*args)))
        except Exception as e:
            conn.send(("error", described(e)))


class FigureProcess:
    """A process forked now that imports pyplot; :meth:`draw` runs a figure function there."""

    def __init__(self) -> None:
        self.proc = None
        if sys.platform != "linux" or threading.active_count() > 1:  # a fork copies one thread only
            return
        ctx = multiprocessing.get_context("fork")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve, args=(child, self.conn), daemon=True)
        self.proc.start()
        child.close()

    def draw(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` (picklable, as its result is) run in the process, or here where there is
        none; its error raised here (an OSError keeps its errno: a full disk is one)."""
        if self.proc is None:
            return fn(*args)
        self.conn.send((fn, args))
        try:
            kind, value = self.conn.recv()
        except EOFError:
            self.proc.join()
            raise RuntimeError(f"the figure process ended without a word (exit code {self.proc.exitcode})") from None
        if kind == "value":
            return value
        raise rebuilt(value, "figure")

    def close(self) -> None:
        """End the process (it may still be importing)."""
        if self.proc is None:
            return
        self.conn.close()
        self.proc.join(CLOSE_TIMEOUT_S)
        if self.proc.exitcode is None:
            self.proc.terminate()
            self.proc.join()
