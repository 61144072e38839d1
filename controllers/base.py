"""The controller interface and the registry that scenarios pick controllers from."""

from __future__ import annotations

import importlib
import importlib.metadata
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np


class Controller:
    """Base class: designed from the linear model (A, B) and its own parameters.

    ``A`` (6×6) and ``B`` (6×2) are eq. 19's matrices; ``dt`` is the control period in s
    (the controller is called every ``dt`` with the state held in between). After each
    call, ``signals`` holds the values of ``signal_names`` (controller internals such as
    ``u_eq``, ``u_sw``, ``s``) for logging; the loop never needs to know which controller
    it runs.
    """

    name: ClassVar[str] = ""
    signal_names: ClassVar[tuple[str, ...]] = ()

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float) -> None:
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        if self.A.shape != (6, 6) or self.B.shape != (6, 2):
            raise ValueError(f"expected A 6×6 and B 6×2, got {self.A.shape} and {self.B.shape}")
        if not dt > 0:
            raise ValueError(f"control period dt must be > 0, got {dt}")
        self.dt = float(dt)
        self.signals = np.zeros(len(self.signal_names))

    def reset(self) -> None:
        """Clear internal state (integrators, filters) before an episode."""
        self.signals[:] = 0.0

    def __call__(self, t: float, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Wheel torques [T1, T2] (N·m) at time t (s) for state x and reference r."""
        raise NotImplementedError

    def closed_loop_poles(self) -> np.ndarray:
        """Poles (1/s) of this controller on the linear model, continuous time."""
        raise NotImplementedError


_REGISTRY: dict[str, type[Controller]] = {}


def register(name: str) -> Callable[[type[Controller]], type[Controller]]:
    """Class decorator: make a controller available to scenarios as ``name``."""

    def deco(cls: type[Controller]) -> type[Controller]:
        if name in _REGISTRY and _REGISTRY[name] is not cls:
            raise ValueError(f"controller name {name!r} is already registered")
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


#: The entry-point group through which an installed package offers controllers:
#: ``[project.entry-points."mip_mj.controllers"] mine = "mypkg.module:MyController"``.
ENTRY_POINT_GROUP = "mip_mj.controllers"


def installed() -> dict[str, importlib.metadata.EntryPoint]:
    """Controllers offered by installed packages (entry points), by name; not yet imported."""
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def available() -> list[str]:
    """Names of the registered controllers and of those installed packages offer."""
    return sorted(set(_REGISTRY) | set(installed()))


def lookup(name: str) -> type[Controller]:
    """The controller class for a registry name, or for ``"package.module:Class"``
    (importing the module registers nothing; the class is used as is)."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    plugin = installed().get(name)
    if plugin is not None:
        try:
            cls = plugin.load()
        except Exception as e:
            raise ValueError(f"controller {name!r} (entry point {plugin.value}): cannot load: {e}") from None
        if not (isinstance(cls, type) and issubclass(cls, Controller)):
            raise ValueError(f"controller {name!r} (entry point {plugin.value}) is not a mip_mj.controllers.Controller")
        return cls
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            cls = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as e:
            raise ValueError(f"cannot import controller {name!r}: {e}") from None
        if not (isinstance(cls, type) and issubclass(cls, Controller)):
            raise ValueError(f"{name!r} is not a mip_mj.controllers.Controller subclass")
        return cls
    raise ValueError(f"unknown controller {name!r}; available: {', '.join(available())}")


def make(name: str, A: np.ndarray, B: np.ndarray, dt: float, **params: Any) -> Controller:
    """Build a controller by registry name with its parameters."""
    cls = lookup(name)
    try:
        return cls(A, B, dt, **params)
    except TypeError as e:
        raise ValueError(f"controller {name!r}: {e}") from None
