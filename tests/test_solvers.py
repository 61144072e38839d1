"""Remembered solver results (mip_mj/solvers.py): the bits scipy returns, read back without
importing scipy; a run read back from them prints what the run that computed them printed;
an unreadable entry is computed again, an unwritable folder is no error, the oldest go first."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from mip_mj import solvers
from mip_mj.controllers.h2 import PAPER_Q, PAPER_R
from mip_mj.robot.linear import state_space


@pytest.fixture
def folder(tmp_path):
    solvers.remember(tmp_path)
    yield tmp_path
    solvers.remember(None)


def design_inputs():
    A, B = state_space()
    return A, B, np.diag(PAPER_Q), PAPER_R * np.eye(2)


def test_a_remembered_result_is_scipys_and_is_read_back(folder, monkeypatch):
    A, B, Q, R = design_inputs()
    first = solvers.solve_continuous_are(A, B, Q, R, s=np.zeros((6, 2)))
    assert np.array_equal(first, scipy.linalg.solve_continuous_are(A, B, Q, R, s=np.zeros((6, 2))))
    assert len(list(folder.glob("*.pickle"))) == 1

    def no_scipy(*_):
        raise AssertionError("computed again")

    monkeypatch.setattr(solvers, "_compute", no_scipy)
    again = solvers.solve_continuous_are(A, B, Q, R, s=np.zeros((6, 2)))
    assert np.array_equal(again, first) and again.tobytes() == first.tobytes()
    with pytest.raises(AssertionError, match="computed again"):  # other arguments: another entry
        solvers.solve_continuous_are(A, B, 2 * Q, R, s=np.zeros((6, 2)))


def test_each_solver_gives_scipys_bits(folder):
    A, B, Q, R = design_inputs()
    Ad = solvers.expm(A * 0.005)
    cases = {"expm": (A * 0.005,), "block_diag": (Q, R), "solve_continuous_lyapunov": (A - 10 * np.eye(6), Q),
             "solve_discrete_lyapunov": (0.5 * np.eye(6), Q), "solve_discrete_are": (Ad, B * 0.005, Q, R)}
    for name, args in cases.items():
        for _ in range(2):  # computed, then read back
            assert getattr(solvers, name)(*args).tobytes() == getattr(scipy.linalg, name)(*args).tobytes(), name
    poles = np.array([-1.0, -2.0, -3.0, -4.0, -5.0, -6.0])
    for _ in range(2):
        K = solvers.place_poles(A, B, poles)
        assert K.tobytes() == scipy.signal.place_poles(A, B, poles).gain_matrix.tobytes()
    assert np.allclose(np.sort(np.linalg.eigvals(A - B @ K).real), np.sort(poles))


def test_an_unreadable_entry_is_computed_again_and_an_unwritable_folder_is_no_error(folder, tmp_path):
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    solvers.expm(A)
    (entry,) = folder.glob("*.pickle")
    entry.write_bytes(entry.read_bytes()[:10])  # cut short
    assert np.array_equal(solvers.expm(A), scipy.linalg.expm(A))
    assert solvers.expm(A).tobytes() == scipy.linalg.expm(A).tobytes() and entry.stat().st_size > 10
    blocked = tmp_path / "file"
    blocked.write_text("")
    solvers.remember(blocked / "solvers")  # under a file: cannot be made
    assert np.array_equal(solvers.expm(A), scipy.linalg.expm(A))


def test_an_interrupted_write_leaves_no_file(folder, monkeypatch):
    def interrupted(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(solvers.pickle, "dump", interrupted)
    with pytest.raises(KeyboardInterrupt):
        solvers.expm(np.eye(3))
    assert list(folder.iterdir()) == []


def test_the_oldest_results_go_first(folder, monkeypatch):
    for k in range(5):
        solvers.expm(np.eye(2) * k)
    for i, e in enumerate(sorted(folder.glob("*.pickle"), key=lambda p: p.stat().st_mtime_ns)):
        os.utime(e, ns=(i, i))  # mtimes apart, oldest first, whatever the clock's grain
    monkeypatch.setattr(solvers, "KEEP", 3)
    monkeypatch.setattr(solvers, "_pruned", False)  # as in a new process
    solvers.expm(np.eye(2) * 5)
    assert len(list(folder.glob("*.pickle"))) == 3
    monkeypatch.setattr(solvers, "_compute", lambda *_: pytest.fail("computed again"))
    for k in (4, 5):  # the newest are kept
        solvers.expm(np.eye(2) * k)


def run(tmp_path, out):
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "mip_mj.run", "disturbance", "--json",
                           "--no-mcap", "--no-rerun", "--out", str(tmp_path / out), "--set", "sim.duration=5"],
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "MIP_MJ_SOLVER_CACHE": str(tmp_path / "solvers")})
    assert done.returncode in (0, 1), done.stderr[-2000:]
    names = {line.split("|")[-1].strip() for line in done.stderr.splitlines() if line.startswith("import time:")}
    return json.loads(done.stdout), names


def test_a_second_run_reads_its_design_back_without_scipy_linalg_and_prints_the_same(tmp_path):
    first, first_imports = run(tmp_path, "a")
    second, second_imports = run(tmp_path, "b")
    assert "scipy.linalg" in first_imports and "scipy.linalg" not in second_imports
    assert any((tmp_path / "solvers").glob("*.pickle"))
    for record in (first, second):
        record.pop("files")
    assert second == first
