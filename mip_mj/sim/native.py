"""MuJoCo's C API from compiled (numba) code: ``mj_step`` and the simulation clock.

``mj_step`` is declared as an external symbol of ``libmujoco`` (``types.ExternalFunction``
after ``llvmlite.binding.load_library_permanently``), which lets numba cache the code that
calls it; the model and data are passed as the raw struct pointers of MuJoCo's Python
bindings, ``MjModel._address`` / ``MjData._address`` (**private** attributes;
tests/test_compiled.py pins what they must do). ``mjData.time`` is a plain double inside the
struct with no array view in the bindings: :func:`time_view` finds its byte offset once by
writing probe values through ``data.time`` and reading them back from the struct, and gives
a one-element float64 array on it. When any of this is unavailable, :func:`available` is
False and the episode runs on the Python loop.

:func:`timers_off` stops MuJoCo's profiling timers while mip-mj steps physics (through the
public C global ``mjcb_time``).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
from llvmlite import binding
from numba import types

#: ``void mj_step(const mjModel* m, mjData* d)``, the pointers passed as integers.
mj_step = types.ExternalFunction("mj_step", types.void(types.intp, types.intp))

_PROBES = (1234.5678901234567, -0.000987654321987)
_SCAN_BLOCK, _SCAN_LIMIT = 256, 1 << 22  # bytes; mjData's sizes and statistics come before time


@functools.cache
def library() -> Path | None:
    """The ``libmujoco`` shared library the bindings use, made visible to numba's linker."""
    found = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))
    if not found:
        return None
    binding.load_library_permanently(str(found[0]))
    return found[0]


def _time_offset_in(data: mujoco.MjData) -> int | None:
    addr, old = data._address, data.time
    try:
        data.time = _PROBES[0]
        want = np.float64(_PROBES[0]).tobytes()
        for base in range(0, _SCAN_LIMIT, _SCAN_BLOCK):  # stops at the first match, inside the struct
            block = ctypes.string_at(addr + base, _SCAN_BLOCK)
            for i in range(0, _SCAN_BLOCK, 8):
                if block[i:i + 8] == want:
                    data.time = _PROBES[1]
                    if ctypes.c_double.from_address(addr + base + i).value == _PROBES[1]:
                        return base + i
                    data.time = _PROBES[0]
        return None
    finally:
        data.time = old


@functools.cache
def time_offset() -> int | None:
    """Byte offset of ``time`` in ``mjData`` (the same for every MjData of this MuJoCo)."""
    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    return _time_offset_in(mujoco.MjData(model))


def time_view(data: mujoco.MjData) -> np.ndarray:
    """A (1,) float64 array aliasing ``data.time`` (valid while ``data`` lives)."""
    off = time_offset()
    if off is None:
        raise RuntimeError("mjData.time not found")
    return np.ctypeslib.as_array((ctypes.c_double * 1).from_address(data._address + off))


def available() -> bool:
    """Whether the compiled loop can drive MuJoCo here (library, pointers, clock found)."""
    try:
        return library() is not None and time_offset() is not None
    except (AttributeError, OSError, ValueError):
        return False


#: Set to 1 to keep MuJoCo's profiling timers running while mip-mj steps physics.
TIMERS_ENV = "MIP_MJ_MUJOCO_TIMERS"


@functools.cache
def _timer_callback() -> ctypes.c_void_p | None:
    """MuJoCo's global ``mjcb_time`` (the timer callback ``mj_step`` times its stages with)."""
    path = library()
    if path is None:
        return None
    try:
        return ctypes.c_void_p.in_dll(ctypes.CDLL(str(path)), "mjcb_time")
    except (OSError, ValueError):
        return None


@contextlib.contextmanager
def timers_off() -> Iterator[None]:
    """MuJoCo's profiling timers (``mjData.timer``) off while the block runs, put back after.

    MuJoCo times every stage of ``mj_step`` through ``mjcb_time``, which the Python
    bindings set to a clock: two clock reads a stage, 12–14 % of a step of this model here
    (README, "Performance"). Nothing in mip-mj reads ``mjData.timer``, and the physics does
    not depend on it (bit-identical samples: tests/test_compiled.py). ``MIP_MJ_MUJOCO_TIMERS=1``
    keeps them (to profile MuJoCo itself). Not for a process whose other threads step
    MuJoCo and read their timers meanwhile."""
    slot = _timer_callback() if os.environ.get(TIMERS_ENV, "") in ("", "0") else None
    if slot is None:
        yield
        return
    old, slot.value = slot.value, None
    try:
        yield
    finally:
        slot.value = old
