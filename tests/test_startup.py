"""What a command loads before it does its job (issue 27): ``run --help`` and ``--list`` load no
physics, no controller and no schema; a command runs without MuJoCo's GL backend and leaves no
MUJOCO_LOG.TXT; ``--list`` shows what each shipped scenario's own file describes."""

import os
import subprocess
import sys

import pytest

from mip_mj.scenario import load, shipped

HEAVY = ("mujoco", "numba", "scipy", "pydantic", "rerun", "mip_mj.controllers", "mip_mj.sim", "mip_mj.scenario.schema")


def imported_by(*argv: str, env: dict | None = None) -> tuple[set[str], str]:
    """The modules ``python -m mip_mj.run ARGV`` imported (from ``-X importtime``), and its stdout."""
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "mip_mj.run", *argv], capture_output=True,
                          text=True, env={**os.environ, **(env or {})}, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    names = {line.split("|")[-1].strip() for line in done.stderr.splitlines() if line.startswith("import time:")}
    return names, done.stdout


@pytest.mark.parametrize("flag", ["--help", "--list"])
def test_help_and_list_load_no_physics(flag):
    names, out = imported_by(flag)
    loaded = sorted(n for n in names for heavy in HEAVY if n == heavy or n.startswith(heavy + "."))
    assert not loaded, f"{flag} imported {loaded[:10]}"
    assert out.strip()


def test_list_shows_each_shipped_scenario_as_its_file_describes_it():
    _, out = imported_by("--list")
    lines = out.strip().splitlines()
    assert [line.split()[0] for line in lines] == shipped.scenario_names()
    for line in lines:
        name = line.split()[0]
        assert line[14:].strip() == load(name).description


def test_a_command_runs_without_gl_and_leaves_no_mujoco_log(tmp_path):
    """A run whose torques MuJoCo cannot integrate makes MuJoCo warn (bad QACC); the command
    prints it and writes no MUJOCO_LOG.TXT, where the same episode run as a library writes one."""
    done = subprocess.run([sys.executable, "-c", "import sys; sys.argv = ['-m']; import mip_mj, os; "
                           "print(os.environ['MUJOCO_GL']); import mujoco; print('glfw' in sys.modules)"],
                          capture_output=True, text=True, env={k: v for k, v in os.environ.items() if k != "MUJOCO_GL"})
    assert done.stdout.split() == ["disable", "False"], done.stderr
    bad = ["actuator.torque_limit=1e9", "controller.name=pid", "controller.params={k_pphi: 1e9}", "sim.duration=0.1"]
    run = subprocess.run([sys.executable, "-m", "mip_mj.run", "nominal", "--out", "logs", "--no-rerun", "--no-mcap",
                          *[a for b in bad for a in ("--set", b)]], capture_output=True, text=True, cwd=tmp_path,
                         timeout=300)
    assert run.returncode == 1 and "Nan, Inf or huge value in QACC" in run.stdout + run.stderr, run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["logs"]
    library = tmp_path / "library"
    library.mkdir()
    subprocess.run([sys.executable, "-c", "from mip_mj import scenario; from mip_mj.sim.loop import simulate; "
                    f"simulate(scenario.load('nominal', {bad!r}))"], cwd=library, capture_output=True, timeout=300)
    assert (library / "MUJOCO_LOG.TXT").exists()
