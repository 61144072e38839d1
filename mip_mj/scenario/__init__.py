"""Scenarios: the schema (:mod:`.schema`) and reading files into it (:mod:`.loading`)."""

from mip_mj.scenario.loading import (
    ListShipped,
    apply_override,
    describe_shipped,
    load,
    locate,
    parse_value,
    validate,
)
from mip_mj.scenario.schema import (
    PARAM_NAMES,
    Actuator,
    ControllerSpec,
    Design,
    Disturbance,
    Initial,
    Logging,
    Randomize,
    Reference,
    Robot,
    Scenario,
    ScenarioError,
    SensorNoise,
    Sim,
    Step,
    Success,
    Sweep,
)

__all__ = [
    "PARAM_NAMES", "Actuator", "ControllerSpec", "Design", "Disturbance", "Initial", "ListShipped", "Logging",
    "Randomize", "Reference", "Robot", "Scenario", "ScenarioError", "SensorNoise", "Sim", "Step", "Success", "Sweep",
    "apply_override", "describe_shipped", "load", "locate", "parse_value", "validate",
]
