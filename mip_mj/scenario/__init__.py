"""Scenarios: the schema (:mod:`.schema`), reading files into it (:mod:`.loading`) and the
shipped ones (:mod:`.shipped`)."""

from mip_mj import lazy_exports
from mip_mj.errors import ScenarioError

# Each name is imported from its module when first used: a command's ``--help`` and ``--list``
# (:class:`.shipped.ListShipped`) build no schema (pydantic's models cost 0.1–0.2 s to build).
__getattr__, __dir__ = lazy_exports(__name__, {
    "loading": ("apply_override", "load", "locate", "parse_value", "validate", "with_values"),
    "schema": ("PARAM_NAMES", "Actuator", "ControllerSpec", "Design", "Disturbance", "Falsify", "Initial",
               "Logging", "Randomize", "Reference", "Robot", "Scenario", "SensorNoise", "Sim", "Step", "Success",
               "Sweep"),
    "shipped": ("ListShipped", "describe_shipped"),
})

__all__ = [
    "PARAM_NAMES", "Actuator", "ControllerSpec", "Design", "Disturbance", "Falsify", "Initial", "ListShipped",
    "Logging", "Randomize", "Reference", "Robot", "Scenario", "ScenarioError", "SensorNoise", "Sim", "Step", "Success",
    "Sweep",
    "apply_override", "describe_shipped", "load", "locate", "parse_value", "validate", "with_values",
]
