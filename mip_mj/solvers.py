"""scipy's solvers as the designs and analyses call them (scipy.linalg's, and pole placement),
remembered on disk for a command that runs one episode (:func:`remember`).

A run's design and its analysis line solve an ARE, a Lyapunov equation and a few matrix
exponentials: ~5 ms of work that cost the command scipy.linalg's import, ≈0.18 s of ≈0.85 s
(docs/performance.md); a pole-placement design cost it scipy.signal's, ≈0.7 s.

With :func:`remember` on, each result is stored under the SHA-256 of the function's name, its
arguments (pickled: each array's dtype, shape, order and every byte), the installed numpy and
scipy versions and the machine (its name and architecture: another CPU may round
differently); a later call with the same arguments reads that result back — the bits scipy
returned — and scipy is not imported. Off (the default: sweeps, tests, the library), every
call is scipy's. About :data:`KEEP` results are kept, the oldest dropped first; an entry that
cannot be read is computed again.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import mip_mj

#: Results kept on disk (1–4 kB each): a process's first write drops the oldest past this.
#: One run of ``realistic`` (its analysis: 256 corners) adds ≈ 520.
KEEP = 4096
_folder: Path | None = None
_context: bytes | None = None
_pruned = False


def default_folder() -> Path:
    """``$MIP_MJ_SOLVER_CACHE``, else ``solvers`` in mip-mj's cache (:func:`mip_mj.cache_home`)."""
    return Path(os.environ.get("MIP_MJ_SOLVER_CACHE") or mip_mj.cache_home() / "solvers")


def remember(folder: Path | None) -> None:
    """Remember results in ``folder`` from now on (None: off, every call is scipy's)."""
    global _folder
    _folder = folder


def _scipy_version() -> bytes:
    """scipy's ``version.py`` (its full version and git revision), read without importing scipy."""
    spec = importlib.util.find_spec("scipy")
    assert spec is not None and spec.origin is not None
    return (Path(spec.origin).parent / "version.py").read_bytes()


def remembered(compute: Callable[..., Any]) -> Callable[..., Any]:
    """``compute`` (a solver that imports scipy itself) with its results remembered where
    :func:`remember` says, under its name and its arguments."""

    @functools.wraps(compute)
    def solver(*args: Any, **kwargs: Any) -> Any:
        return _call(compute, args, kwargs)

    return solver


def _call(compute: Callable[..., Any], args: tuple, kwargs: dict[str, Any]) -> Any:
    """``compute(*args, **kwargs)``, read back where it was remembered."""
    global _context
    if _folder is None:
        return _compute(compute, args, kwargs)
    if _context is None:
        host = os.uname()
        _context = b"\0".join([np.__version__.encode(), _scipy_version(), host.nodename.encode(),
                                host.machine.encode()])
    key = hashlib.sha256(pickle.dumps((compute.__name__, _context, args, kwargs), protocol=5)).hexdigest()
    path = _folder / f"{key}.pickle"
    try:
        with open(path, "rb") as f:
            return pickle.load(f)
    except OSError:  # not there (or no folder): computed and written
        pass
    except Exception:  # unreadable (cut short): computed and written again
        with contextlib.suppress(OSError):
            path.unlink()
    result = _compute(compute, args, kwargs)
    _store(path, result)
    return result


def _compute(compute: Callable[..., Any], args: tuple, kwargs: dict[str, Any]) -> Any:
    return compute(*args, **kwargs)


def _store(path: Path, result: Any) -> None:
    """Write ``result`` whole or not at all; a folder that cannot be written is no error."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as f:
            pickle.dump(result, f, protocol=5)
        os.replace(tmp, path)
    except BaseException as e:  # a full disk, a read-only folder (no error), Ctrl-C (raised): no stray file
        with contextlib.suppress(OSError):
            tmp.unlink()
        if not isinstance(e, OSError):
            raise
        return
    global _pruned
    if not _pruned:  # once per process: the folder listed once, however many results it adds
        _pruned = True
        with contextlib.suppress(OSError):
            entries = sorted(path.parent.glob("*.pickle"), key=lambda p: p.stat().st_mtime_ns)
            for old in entries[:max(0, len(entries) - KEEP)]:
                old.unlink(missing_ok=True)


# Each solver imports scipy where it computes: scipy.linalg ≈0.18 s, scipy.signal ≈0.7 s, which
# a remembered result does not pay.


@remembered
def expm(A: np.ndarray) -> np.ndarray:
    """e^A (``scipy.linalg.expm``)."""
    import scipy.linalg

    return scipy.linalg.expm(A)


@remembered
def block_diag(*blocks: np.ndarray) -> np.ndarray:
    """The blocks on the diagonal of one matrix (``scipy.linalg.block_diag``)."""
    import scipy.linalg

    return scipy.linalg.block_diag(*blocks)


@remembered
def solve_continuous_are(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
                         s: np.ndarray | None = None) -> np.ndarray:
    """P of AᵀP + PA − (PB + S) R⁻¹ (PB + S)ᵀ + Q = 0 (``scipy.linalg.solve_continuous_are``)."""
    import scipy.linalg

    return scipy.linalg.solve_continuous_are(A, B, Q, R, s=s)


@remembered
def solve_discrete_are(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
                       s: np.ndarray | None = None) -> np.ndarray:
    """P of the discrete ARE (``scipy.linalg.solve_discrete_are``)."""
    import scipy.linalg

    return scipy.linalg.solve_discrete_are(A, B, Q, R, s=s)


@remembered
def solve_continuous_lyapunov(A: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """X of AX + XAᵀ = Q (``scipy.linalg.solve_continuous_lyapunov``)."""
    import scipy.linalg

    return scipy.linalg.solve_continuous_lyapunov(A, Q)


@remembered
def solve_discrete_lyapunov(A: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """X of AXAᵀ − X + Q = 0 (``scipy.linalg.solve_discrete_lyapunov``)."""
    import scipy.linalg

    return scipy.linalg.solve_discrete_lyapunov(A, Q)


@remembered
def place_poles(A: np.ndarray, B: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """K with eig(A − BK) = ``poles`` (``scipy.signal.place_poles(A, B, poles).gain_matrix``)."""
    import scipy.signal

    return scipy.signal.place_poles(A, B, poles).gain_matrix
