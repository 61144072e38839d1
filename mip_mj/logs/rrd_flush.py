"""Flushing a Rerun recording to its file without hanging on a full disk.

Rerun's file sink stops writing when the disk is full (or a file-size limit is hit) and its
flush then waits forever, as does the recording's ``__del__``. :func:`flush` waits while the
file keeps growing and raises :class:`WriterStalledError` once it has not grown for
``STALL_S`` seconds; the stalled recording is kept referenced so that nothing waits on it
before the command exits (the command wrapper then ends the process at once).
"""

from __future__ import annotations

from pathlib import Path

import rerun as rr

from mip_mj.errors import WriterStalledError, one_line

#: Seconds without growth of the file (while a flush is still pending) that count as stalled.
STALL_S = 5.0
_STALLED: list[rr.RecordingStream] = []


def flush(rec: rr.RecordingStream, path: Path) -> None:
    """Flush ``rec`` into ``path``; WriterStalledError when the writing stops."""
    size, still = -1, 0.0
    while True:
        try:
            rec.flush(timeout_sec=1.0)
            return
        except Exception as e:  # a timeout, or the file writer gave up
            now = path.stat().st_size if path.exists() else -1
            size, still = now, (still + 1.0 if now == size else 0.0)
            if still >= STALL_S:
                _STALLED.append(rec)
                raise WriterStalledError(f"Rerun stopped writing {path.name} at {now} bytes "
                                         f"(disk full?): {one_line(e)}") from None
