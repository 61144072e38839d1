"""Ctrl-C and SIGTERM held off while a piece of work must stay whole (a chunk handed to the
logs, the logs closing), then raised as KeyboardInterrupt once it is."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

STOPS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def stops_deferred() -> Iterator[list[int]]:
    """Ctrl-C and SIGTERM held while the block runs: the list yielded holds the signals that
    arrived (the caller raises them with :func:`raise_stops` when its work is whole). Outside
    the main thread, where signals are not delivered, it holds nothing."""
    caught: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield caught
        return
    previous = {}
    try:  # each handler restored that was replaced, even when a stop comes between the two
        for s in STOPS:
            previous[s] = signal.signal(s, lambda signum, _frame: caught.append(signum))
        yield caught
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def raise_stops(caught: list[int]) -> None:
    """KeyboardInterrupt (named after the first signal) when a stop was held."""
    if caught:
        raise KeyboardInterrupt(signal.Signals(caught[0]).name)
