"""Scenario files: safe YAML loading, ``--set`` overrides, shipped scenarios by name.

A scenario is YAML validated (:mod:`mip_mj.scenario.schema`) before anything runs; the
controller's parameters are validated against the controller's declaration. Errors are
raised as :class:`ScenarioError`, one line per problem, naming the file and the key path.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from mip_mj.errors import ScenarioError
from mip_mj.scenario import shipped
from mip_mj.scenario.schema import MAX_YAML_BYTES, MAX_YAML_NODES, ControllerSpec, Scenario

_BoundedLoader = yaml.SafeLoader  # no tags that build Python objects
_FLOAT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _check_expanded_size(doc: Any, limit: int = MAX_YAML_NODES) -> None:
    """Refuse documents whose aliases expand to more than ``limit`` values ("billion
    laughs"): PyYAML shares aliased objects, but validation and logging would walk them."""
    count, stack = 0, [doc]
    while stack:
        obj = stack.pop()
        count += 1
        if count > limit:
            raise yaml.YAMLError(f"more than {limit} values after alias expansion")
        if isinstance(obj, dict):
            stack.extend(obj.keys())
            stack.extend(obj.values())
        elif isinstance(obj, list):
            stack.extend(obj)


def _format(source: str, err: ValidationError) -> str:
    """Every problem pydantic found, on one line: ``source: path: what; path: what``."""
    problems = []
    for e in err.errors():
        path = ".".join(str(p) for p in e["loc"]) or "(top level)"
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        problems.append(f"{path}: {' '.join(msg.split())}")
    return f"{source}: " + "; ".join(problems)


def parse_value(text: str) -> Any:
    """A ``--set`` value: YAML scalar/flow syntax (``60``, ``true``, ``[1, 2]``, ``h2``, ``1e-3``
    a number), under the same bounds as a file (size, alias expansion)."""
    if len(text) > MAX_YAML_BYTES:
        raise ScenarioError(f"--set value longer than {MAX_YAML_BYTES} characters")
    try:
        value = yaml.load(text, Loader=_BoundedLoader)
    except yaml.YAMLError:
        return text
    try:
        _check_expanded_size(value)
    except yaml.YAMLError as e:
        raise ScenarioError(f"--set {text[:40]!r}...: {e}") from None
    if isinstance(value, str) and _FLOAT.fullmatch(value.strip()):
        return float(value)  # YAML 1.1 reads 1e-3 (no dot) as a string
    return value


def apply_override(doc: dict[str, Any], assignment: str) -> None:
    """Apply ``key.path=value`` to a raw scenario mapping (list items by index)."""
    key, sep, value = assignment.partition("=")
    if not sep or not key:
        raise ScenarioError(f"--set {assignment!r}: expected key.path=value")
    parts = key.split(".")
    node: Any = doc
    for i, part in enumerate(parts[:-1]):
        nxt = node[int(part)] if isinstance(node, list) and part.isdigit() and int(part) < len(node) else None
        if isinstance(node, dict):
            nxt = node.setdefault(part, {})
        if not isinstance(nxt, (dict, list)):
            where = ".".join(parts[: i + 1])
            if isinstance(node, list):
                raise ScenarioError(f"--set {key}: no list item {where} (the list has {len(node)} items)")
            raise ScenarioError(f"--set {key}: {where} is not a mapping")
        node = nxt
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise ScenarioError(f"--set {key}: no list item {last}")
        node[int(last)] = parse_value(value)
    else:
        node[last] = parse_value(value)


def locate(name: str | Path) -> Path:
    """A scenario file: ``name`` if it exists, else the shipped scenario of that name
    (``"disturbance"`` → the package's ``disturbance.yaml``)."""
    path = Path(name)
    if path.exists():
        return path
    found = shipped.scenario_path(str(name))
    if found is not None:
        return found
    raise ScenarioError(f"{name}: no such file, and no shipped scenario of that name "
                        f"(shipped: {', '.join(shipped.scenario_names())})")


def load(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Read, override and validate a scenario.

    Parameters
    ----------
    path : str or pathlib.Path
        A YAML file, or a shipped scenario's name (``"disturbance"``).
    overrides : sequence of str
        ``key.path=value`` assignments, applied in order (``--set``).

    Returns
    -------
    Scenario
        The validated, frozen scenario; its ``source`` is the file it came from.

    Raises
    ------
    ScenarioError
        One line naming the file (or the ``--set``), the key path and what is wrong.
    """
    path = locate(path)
    src = str(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise ScenarioError(f"{src}: cannot read: {e.strerror}") from None
    if len(raw) > MAX_YAML_BYTES:
        raise ScenarioError(f"{src}: file larger than {MAX_YAML_BYTES} bytes")
    if not raw.strip():
        raise ScenarioError(f"{src}: empty scenario file (at least a name or one key is expected)")
    try:
        doc = yaml.load(raw.decode("utf-8"), Loader=_BoundedLoader)
        _check_expanded_size(doc)
    except UnicodeDecodeError:
        raise ScenarioError(f"{src}: not UTF-8 text") from None
    except yaml.YAMLError as e:
        raise ScenarioError(f"{src}: invalid YAML: {' '.join(str(e).split())}") from None
    if doc is None:
        raise ScenarioError(f"{src}: empty scenario file (only comments; at least one key is expected)")
    if not isinstance(doc, dict):
        raise ScenarioError(f"{src}: (top level): expected a mapping of keys, got {type(doc).__name__}")
    for assignment in overrides:
        apply_override(doc, assignment)
    doc.setdefault("name", path.stem)
    try:
        return validate(doc, src)
    except ScenarioError as e:
        raise _blamed(e, src, overrides) from None


def _blamed(e: ScenarioError, src: str, overrides: list[str] | tuple[str, ...]) -> ScenarioError:
    """The error of a scenario that fails on a key one of the ``--set`` overrides wrote, as that
    override's (the file itself may be fine); any other error as it is."""
    text = str(e).removeprefix(f"{src}: ")
    field = text.split(": ", 1)[0]
    for assignment in reversed(overrides):  # the last --set of a key is the one that counts
        key = assignment.partition("=")[0]
        if field == key or field.startswith(key + ".") or key.startswith(field + "."):
            return ScenarioError(f"--set {assignment}: {text} (overriding {src})")
    return e


def validate(doc: dict[str, Any], source: str = "<scenario>") -> Scenario:
    """Validate a raw mapping as a scenario.

    Parameters
    ----------
    doc : dict
        The scenario's keys, as YAML reads them (a ``--set`` already applied).
    source : str
        Where it came from, for the messages and the scenario's ``source``.

    Returns
    -------
    Scenario
        Validated and frozen, its controller's name resolved and its parameters checked.

    Raises
    ------
    ScenarioError
        One line naming ``source``, the key path and what is wrong.
    """
    try:
        sc = Scenario.model_validate({**doc, "source": None})
    except ValidationError as e:
        raise ScenarioError(_format(source, e)) from None
    return sc.model_copy(update={"source": source, "controller": _checked_controller(sc.controller, source)})


def _checked_controller(spec: ControllerSpec, source: str) -> ControllerSpec:
    """The controller's name resolved and its parameters validated against its declaration."""
    from mip_mj import controllers  # the registry (controllers never import this module)

    try:
        controllers.lookup(spec.name)
    except ValueError as e:
        raise ScenarioError(f"{source}: controller.name: {e}") from None
    try:
        params = controllers.check_params(spec.name, spec.params)
    except ValueError as e:
        problems = "; ".join(f"controller.{line}" for line in str(e).splitlines())
        raise ScenarioError(f"{source}: {problems}") from None
    return spec.model_copy(update={"params": params})


def with_values(sc: Scenario, values: dict[str, float]) -> Scenario:
    """A scenario with some of its values changed, as the worst-case search sets them.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    values : dict
        ``--set`` keys and their values (``{"initial.phi": 0.02, "disturbances.0.start": 4.0}``).

    Returns
    -------
    Scenario
        ``sc`` with those values, validated again, with ``sc``'s source.

    Raises
    ------
    ScenarioError
        Naming the key that cannot be set.
    """
    doc = sc.model_dump(mode="json")
    for key, value in values.items():
        apply_override(doc, f"{key}={float(value)!r}")
    return validate(doc, sc.source or "<scenario>").model_copy(update={"source": sc.source})
