"""Scenarios: the schema (:mod:`.schema`) and reading files into it (:mod:`.loading`)."""

from mip_mj.errors import ScenarioError
from mip_mj.scenario.loading import (
    ListShipped,
    apply_override,
    describe_shipped,
    load,
    locate,
    parse_value,
    validate,
    with_values,
)
from mip_mj.scenario.schema import (
    PARAM_NAMES,
    Actuator,
    ControllerSpec,
    Design,
    Disturbance,
    Falsify,
    Initial,
    Logging,
    Randomize,
    Reference,
    Robot,
    Scenario,
    SensorNoise,
    Sim,
    Step,
    Success,
    Sweep,
)

__all__ = [
    "PARAM_NAMES", "Actuator", "ControllerSpec", "Design", "Disturbance", "Falsify", "Initial", "ListShipped",
    "Logging", "Randomize", "Reference", "Robot", "Scenario", "ScenarioError", "SensorNoise", "Sim", "Step", "Success",
    "Sweep",
    "apply_override", "describe_shipped", "load", "locate", "parse_value", "validate", "with_values",
]
