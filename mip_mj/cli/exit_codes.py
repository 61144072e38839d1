"""Every command's exit codes, and the wrapper that turns what went wrong into one of them.

0 success; 1 the criteria failed (a verdict); 2 bad input (nothing ran, nothing written);
3 the run itself failed (a controller raised, MuJoCo refused to go on, the disk is full, ...);
130 interrupted (Ctrl-C or SIGTERM; what ran is kept). One line on stderr, no traceback
(``--debug`` shows it). Commands use :func:`command` on their ``main(argv, prog)``.
"""

from __future__ import annotations

import errno
import functools
import os
import signal
import sys
import traceback
from collections.abc import Callable
from enum import IntEnum
from typing import Any, TextIO

import mip_mj
from mip_mj.errors import BadInputError, Interrupted, RunFailedError, WriterStalledError, one_line
from mip_mj.robot import mujoco_log


class Exit(IntEnum):
    OK = 0
    CRITERIA_FAILED = 1
    BAD_INPUT = 2
    RUN_FAILED = 3
    INTERRUPTED = 130


def _on_sigterm(signum: int, frame: object) -> None:
    raise Interrupted(f"signal {signal.Signals(signum).name}")


def _message(e: BaseException) -> tuple[Exit, str]:
    if isinstance(e, BadInputError):
        return Exit.BAD_INPUT, f"error: {e}"
    if isinstance(e, KeyboardInterrupt) or (isinstance(e, ImportError) and _caused_by(e, KeyboardInterrupt)):
        return Exit.INTERRUPTED, "interrupted"  # (a C extension whose import a Ctrl-C broke: ImportError)
    if isinstance(e, RunFailedError):
        return Exit.RUN_FAILED, f"error: {e}"
    if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT):
        return Exit.RUN_FAILED, f"error: disk full: {one_line(e)}"
    if isinstance(e, MemoryError):
        return Exit.RUN_FAILED, "error: out of memory (see --max-memory)"
    return Exit.RUN_FAILED, f"error: {type(e).__name__}: {one_line(e)} (--debug shows the traceback)"


def _caused_by(e: BaseException | None, kind: type[BaseException]) -> bool:
    """Whether ``e`` or an exception in its chain (cause, else context) is a ``kind``."""
    while e is not None:
        if isinstance(e, kind):
            return True
        e = e.__cause__ or e.__context__
    return False


def _leave(code: int) -> None:
    """End the process now with ``code``, its output flushed (no interpreter shutdown)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


class _StdoutWhoseReaderMayLeave:
    """``sys.stdout`` while a command runs: when the reader of its pipe has gone (``| head``,
    ``| true``), what is still printed is dropped (stdout becomes /dev/null) and the command
    goes on to its own exit code, instead of ending in BrokenPipeError."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._reader_gone()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._reader_gone()

    def _reader_gone(self) -> None:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, self._stream.fileno())
        finally:
            os.close(devnull)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def command(main: Callable[[list[str]], int] | None = None, *, leave: bool = False) -> Any:
    """Wrap ``main(argv) -> int``: strips ``--debug`` from argv, makes SIGTERM an interrupt,
    keeps MuJoCo from writing ``MUJOCO_LOG.TXT``, and maps BadInputError → 2, RunFailedError /
    disk full / any other exception → 3, Ctrl-C / SIGTERM → 130, each as one line on stderr.
    ``@command(leave=True)``: run as a command, the process ends as soon as ``main`` returns,
    its output flushed, without the interpreter's shutdown (≈0.1–0.15 s of a short run tearing
    down numba, scipy and MuJoCo): for a command that has written and joined all it started."""
    if main is None:
        return functools.partial(command, leave=leave)

    @functools.wraps(main)
    def wrapped(argv: list[str] | None = None, prog: str | None = None) -> int:
        argv = list(sys.argv[1:] if argv is None else argv)
        debug = "--debug" in argv
        argv = [a for a in argv if a != "--debug"]
        mujoco_log.keep_off_disk()
        previous = None
        try:
            previous = signal.signal(signal.SIGTERM, _on_sigterm)
        except ValueError:  # not the main thread: leave signals alone
            pass
        stdout = sys.stdout
        if not isinstance(stdout, _StdoutWhoseReaderMayLeave) and hasattr(stdout, "fileno"):
            sys.stdout = _StdoutWhoseReaderMayLeave(stdout)  # type: ignore[assignment]
        try:
            code = int(main(argv) if prog is None else main(argv, prog=prog))
        except SystemExit:
            raise
        except BaseException as e:
            code, text = _message(e)
            if debug:
                traceback.print_exc()
            print(text, file=sys.stderr)
            if _caused_by(e, WriterStalledError):
                _leave(int(code))
        finally:
            if sys.stdout is not stdout:
                sys.stdout.flush()  # what is buffered goes now, or nowhere if the reader left
                sys.stdout = stdout
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
        if (code == Exit.INTERRUPTED or leave) and mip_mj.AS_COMMAND:
            # CPython ends a process by SIGINT (status −2) whatever its exit code, once a Ctrl-C has
            # passed through some of its own code paths (seen during imports); 130 it is.
            _leave(int(code))
        return int(code)

    return wrapped
