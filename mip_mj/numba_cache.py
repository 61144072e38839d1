"""Where numba caches the compiled loop: a folder named after a hash of every source the
compiled code is built from.

numba keys a cached function on its own file only: ``run_chunk`` (``compiled_loop.py``)
inlines the control laws (``controllers/kernels.py``), the step (``sim/step.py``) and the state read
(``plant_kernel.py``), so a change there — an upgrade, an edit — would otherwise keep
running the old machine code. Those modules compile with :func:`cached_njit`, which points
numba at this folder for their functions only (numba fixes a function's cache folder when it
is decorated): a user's own ``@njit(cache=True)`` code keeps numba's default. The folder
is under ``$NUMBA_CACHE_DIR`` when set, else in :func:`mip_mj.cache_home`.

A cached function loads without numba's registry refresh (:func:`load_overload`): that
refresh imports and installs every implementation numba has (its NumPy, linalg, random,
typed containers, ... and scipy.linalg for BLAS), 0.3–0.45 s once per process, which a
cached load does not use; a compile still refreshes first (numba's compiler does so itself).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
from numba.core import caching
from numba.core.runtime import rtsys

import mip_mj

#: The modules whose source the cached machine code is compiled from.
SOURCES = ("mip_mj.sim.compiled_loop", "mip_mj.sim.step", "mip_mj.robot.plant_kernel", "mip_mj.sim.native",
           "mip_mj.controllers.kernels")


def _origin(module: str) -> Path:
    package, _, name = module.rpartition(".")
    spec = importlib.util.find_spec(package)  # the package's folder, without importing the module
    assert spec is not None and spec.submodule_search_locations is not None
    return Path(next(iter(spec.submodule_search_locations))) / f"{name}.py"


def source_hash(texts: list[bytes]) -> str:
    """The first 16 hex digits of the SHA-256 of the sources (and numba's version)."""
    h = hashlib.sha256(numba.__version__.encode())
    for text in texts:
        h.update(len(text).to_bytes(8, "little") + text)
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    root = os.environ.get("NUMBA_CACHE_DIR") or mip_mj.cache_home()
    return Path(root) / f"numba-{source_hash([_origin(m).read_bytes() for m in SOURCES])}"


CACHE_DIR = str(cache_dir())


def cached_njit(**options: Any) -> Callable[[Callable], Any]:
    """``numba.njit(cache=True, **options)`` with its cache in :data:`CACHE_DIR`."""

    def decorate(fn: Callable) -> Any:
        previous = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = CACHE_DIR
        try:
            return numba.njit(cache=True, **options)(fn)
        finally:
            numba.config.CACHE_DIR = previous

    return decorate


_numba_load_overload = caching.Cache.load_overload


def load_overload(cache: caching.Cache, sig: Any, target_context: Any) -> Any:
    """numba's ``Cache.load_overload`` (a cached function's machine code loaded for ``sig``)
    without its ``target_context.refresh()``: only numba's runtime (NRT), which loaded code
    links against, is set up. numba's own load, refresh included, where that fails."""
    try:
        rtsys.initialize(target_context)
        with cache._guard_against_spurious_io_errors():
            return cache._load_overload(sig, target_context)
    except Exception:
        return _numba_load_overload(cache, sig, target_context)


caching.Cache.load_overload = load_overload
