"""The package's layers, read from its own imports: each subpackage imports only the layers
below it (data flows one way: scenario → robot → controller → loop → trajectory → verdict and
logs), there is no import cycle, and a light part of a package does not load its heavy parts."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: Bottom first. A room may import its own layer and any layer before it in this list.
LAYERS = (
    ("errors", "numba_cache", "solvers", "__init__"),
    ("robot",),
    ("controllers",),
    ("scenario",),
    ("analysis", "sim", "plotting", "figure_process"),
    ("verdict",),
    ("logs",),
    ("cli", "gym"),
    ("sweep", "run", "replay", "analyze", "__main__"),
    ("falsify", "report", "bench"),
)
LEVEL = {room: i for i, rooms in enumerate(LAYERS) for room in rooms}


def room_of(module: str) -> str | None:
    """``mip_mj.sim.episode`` → ``sim``; ``mip_mj`` → ``__init__``; outside the package → None."""
    parts = module.split(".")
    if parts[0] != "mip_mj":
        return None
    return parts[1] if len(parts) > 1 else "__init__"


def sources():
    for path in sorted((ROOT / "mip_mj").rglob("*.py")):
        rel = path.relative_to(ROOT / "mip_mj").with_suffix("")
        yield ".".join(("mip_mj", *rel.parts)).removesuffix(".__init__"), path
    for path in sorted((ROOT / "controllers").glob("*.py")):
        yield f"mip_mj.controllers.{path.stem}".removesuffix(".__init__"), path


def imports(path: Path):
    """The mip_mj modules a file imports, at any depth of its code (a lazy import counts)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
            for alias in node.names:
                yield f"{node.module}.{alias.name}"
        elif isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)


def test_every_room_has_a_layer():
    rooms = {room_of(m) for m, _ in sources()}
    assert rooms <= set(LEVEL), rooms - set(LEVEL)


def test_no_import_runs_up_a_layer():
    upward = []
    for module, path in sources():
        here = LEVEL[room_of(module)]
        for target in imports(path):
            room = room_of(target)
            if room in LEVEL and LEVEL[room] > here:
                upward.append(f"{module} imports {target}")
    assert upward == []


def test_no_import_cycle_between_modules():
    known = dict(sources())
    graph = {m: {t for t in imports(p) if t in known and t != m} for m, p in known.items()}
    for m in graph:  # a package's face imported through it: its submodules are not its own imports
        graph[m] = {t for t in graph[m] if not m.startswith(t + ".")}
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in graph[m]:
            if state.get(t) == 1:
                pytest.fail("import cycle: " + " → ".join([*path[path.index(t):], t]))
            if t not in state:
                visit(t, [*path, t])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])


@pytest.mark.parametrize(("module", "absent"), [
    ("mip_mj.analysis.sampled_loop", ("mip_mj.sim", "mip_mj.sweep.pool", "mip_mj.sweep.executors", "mip_mj.logs")),
    ("mip_mj.sweep.designs", ("mip_mj.sweep.pool", "mip_mj.sweep.executors", "mip_mj.sweep.command")),
    ("mip_mj.sweep.statistics", ("mip_mj.sweep.pool", "mip_mj.sim.compiled_loop")),
])
def test_a_light_part_loads_no_heavy_part(module, absent):
    code = f"import sys, {module}; print(sorted(m for m in sys.modules if m.startswith({absent!r})))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
