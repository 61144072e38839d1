import contextlib
import csv
import signal
from pathlib import Path

import numpy as np
import pytest

from mip_mj import controllers
from mip_mj.robot.params import NOMINAL

#: The shipped robustness scenario (the sweep's), by path.
ROBUSTNESS = str(Path(__file__).resolve().parent.parent / "scenarios" / "robustness.yaml")

#: A few ±25 % draws used across the physics tests.
DRAW_SEEDS = (1, 2, 3)


@pytest.fixture(params=("nominal", *DRAW_SEEDS), ids=lambda s: f"params-{s}")
def params(request):
    return NOMINAL if request.param == "nominal" else NOMINAL.randomized(request.param, 0.25)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@contextlib.contextmanager
def registered(classes):
    """Register test controllers (name → class) for the duration of the block only."""
    for name, cls in classes.items():
        controllers.register(name)(cls)
    try:
        yield
    finally:
        for name in classes:
            controllers.unregister(name)


def csv_rows(path):
    """A CSV file's rows as dicts of strings (results.csv, evaluations.csv)."""
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.fixture(autouse=True)
def _ctrl_c_not_ignored():
    """Each test starts with Ctrl-C delivered as KeyboardInterrupt: an ignored SIGINT in this
    process (set by Python code or by a library's C code, which ``signal.getsignal`` does not see)
    would be inherited by every command a later test starts, which would then never see its
    Ctrl-C. Setting Python's own handler (reset to the default in a child at exec) undoes both."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    yield


def run_offscreen(script, backend, timeout):
    """Run ``script`` (Python source) in a subprocess with MuJoCo's ``backend`` (egl, osmesa) for
    offscreen rendering; skip the test where the script says (exit 77) that MuJoCo cannot
    render there, else assert it succeeded."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    p = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=timeout)
    if p.returncode == 77:
        pytest.skip(f"MUJOCO_GL={backend}: MuJoCo cannot render offscreen on this machine (detected)")
    assert p.returncode == 0, p.stderr[-2000:]
