"""Output files: unique names and atomic writes (never overwrite, never half-written)."""

from __future__ import annotations

import datetime as _dt
import os
import re
from collections.abc import Callable
from pathlib import Path


def unique_stem(out_dir: Path, name: str, seed: int, suffixes: tuple[str, ...]) -> Path:
    """``out_dir/<name>_<UTC time>_seed<N>`` (plus ``-2``, ``-3`` ... if taken by any suffix or
    reserved by another run), reserved atomically: the hidden marker :func:`reservation` is
    created with O_EXCL, so concurrent runs into one folder never pick the same name. The caller
    removes the marker (:func:`release`) once its files are in place."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-") or "scenario"
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    base = out_dir / f"{safe}_{now}_seed{seed}"
    stem, i = base, 1
    while True:
        if not any(stem.with_name(stem.name + s).exists() for s in suffixes):
            try:
                os.close(os.open(reservation(stem), os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
                return stem
            except FileExistsError:
                pass
        i += 1
        stem = base.with_name(f"{base.name}-{i}")


def reservation(stem: Path) -> Path:
    """The hidden marker that holds ``stem`` for the run writing its files."""
    return stem.with_name(f".{stem.name}.reserved")


def release(stem: Path) -> None:
    reservation(stem).unlink(missing_ok=True)


def write_atomic(path: Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary name beside ``path``, then rename it into place.
    Refuses to replace an existing file; removes the temporary on any error."""
    if path.exists():
        raise FileExistsError(f"{path} exists; not overwriting")
    tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
    try:
        write(tmp)
        os.link(tmp, path)  # fails if path appeared meanwhile: no overwrite
    finally:
        tmp.unlink(missing_ok=True)
    return path
