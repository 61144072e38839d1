"""Balance controllers for the mobile inverted pendulum (``mip_mj.controllers``).

Pure numpy/scipy on the paper's 6-state ``[x, ẋ, ψ, ψ̇, φ, φ̇]`` (eq. 13) and a reference
state of the same shape; outputs are wheel torques ``[T1, T2]`` in N·m (T1 = right wheel).
Nothing here imports MuJoCo, so a controller runs on the linear model and on the robot alike.
"""

# Importing the modules registers the built-in controllers.
from mip_mj.controllers import discrete, h2, integral, pid, policy, robust, smc, surface  # noqa: F401
from mip_mj.controllers.base import (
    Controller,
    DesignContext,
    SmallSignal,
    allow_plugins,
    available,
    check_params,
    effective_params,
    lookup,
    make,
    parameter_model,
    plugins,
    register,
    unregister,
)

__all__ = ["Controller", "DesignContext", "SmallSignal", "allow_plugins", "available", "check_params",
           "effective_params", "lookup", "make", "parameter_model", "plugins", "register", "unregister"]
