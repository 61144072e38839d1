"""What a user meets at the command line, tried as a user would: a pipe whose reader leaves,
Ctrl-C while a command is still starting, a bad ``--set``, output that must not change order
between identical runs, and figures that must not print a negative cost."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from mip_mj.controllers import kernels
from mip_mj.controllers.base import Kernel
from mip_mj.errors import ScenarioError
from mip_mj.scenario import load

PY = sys.executable


def closed_reader(args: list[str]) -> subprocess.CompletedProcess:
    """``python -m ARGS | true``: the reader exits before the command writes."""
    with subprocess.Popen(["true"], stdin=subprocess.PIPE) as reader:
        reader.wait()
        return subprocess.run([PY, "-m", *args], stdout=reader.stdin, stderr=subprocess.PIPE, text=True,
                              timeout=120)


@pytest.mark.parametrize("args", [["mip_mj.run", "--list"],
                                  ["mip_mj.run", "disturbance", "--json", "--no-mcap", "--no-rerun",
                                   "--set", "sim.duration=0.5", "--set", "disturbances=[]", "--out", "{tmp}"]])
def test_a_reader_that_left_is_no_error(args, tmp_path):
    done = closed_reader([a.replace("{tmp}", str(tmp_path)) for a in args])
    assert "BrokenPipe" not in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert done.returncode in (0, 1)  # the command's own verdict, not "the run failed"


def test_ctrl_c_while_starting_is_one_line_and_130():
    proc = subprocess.Popen([PY, "-m", "mip_mj.run", "disturbance", "--no-mcap", "--no-rerun"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(0.4)  # still importing (the imports take ~2 s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "Traceback" not in err and err.strip().startswith("interrupted")


def test_a_bad_set_key_is_blamed_on_the_set_not_the_file():
    with pytest.raises(ScenarioError, match=r"^--set sim\.bogus=1: sim\.bogus: unknown key \(overriding .*disturbance"):
        load("disturbance", ["sim.bogus=1"])
    with pytest.raises(ScenarioError, match=r"^--set sim\.duration=-1: sim\.duration:"):
        load("disturbance", ["sim.duration=-1"])


def test_analyze_prints_the_controller_parameters_in_one_order():
    lines = set()
    for hash_seed in ("1", "2", "3", "4"):
        out = subprocess.run([PY, "-m", "mip_mj.analyze", "disturbance", "--no-margin"], capture_output=True,
                             text=True, env={**os.environ, "PYTHONHASHSEED": hash_seed}, check=False).stdout
        lines.add(next(line for line in out.splitlines() if line.startswith("controller")))
    assert len(lines) == 1, lines


def test_a_difference_below_the_noise_is_not_printed_as_a_cost():
    from mip_mj.bench.command import figure_line

    line = figure_line("MCAP + Rerun", {"us_per_step": -4.51, "ratio_to_bare": -0.4, "bare_us": 11.2}, 11.0)
    assert "-4.51" not in line and "−" not in line and "below the noise" in line
    assert "1.50" in figure_line("x", {"us_per_step": 16.5, "ratio_to_bare": 1.5, "bare_us": 11.0}, 11.0)


def test_a_run_too_short_to_settle_says_so():
    from mip_mj.report.responses import recovery

    assert recovery(None, 2.5) == "has not settled within the 2.5 s the run lasts after it"
    assert recovery(4.155, 7.5).startswith("recovers within 4.15")


def test_an_unknown_control_law_raises_on_both_paths():
    with pytest.raises(ValueError, match="unknown control law number 99"):
        Kernel(99, np.zeros(1), np.zeros(0))
    u, sig = np.zeros(2), np.zeros(7)
    with pytest.raises(ValueError, match="unknown control law"):
        kernels.control(99, 0.0, np.zeros(6), np.zeros(6), np.zeros(29), np.zeros(0), u, sig)


def test_kernel_parameters_are_packed_by_name():
    layout = kernels.UNIT_VECTOR_SMC_PARAMS
    K, S = np.arange(12.0).reshape(2, 6), 100 + np.arange(12.0).reshape(2, 6)
    p = layout.pack(K=K, S=S, alpha=1.0, beta=0.2, epsilon=3.0, k=4.0, delta=0.5)
    assert p[kernels.UV_K + 7] == K[1, 1] and p[kernels.UV_S] == S[0, 0] and p[kernels.UV_BETA] == 0.2
    assert p[kernels.UV_DELTA] == 0.5 and len(p) == 29
    with pytest.raises(ValueError, match="expected"):
        layout.pack(K=K, S=S, alpha=1.0, beta=0.2, epsilon=3.0, k=4.0)  # delta missing
    with pytest.raises(ValueError, match="S has 6 values, expected 12"):
        layout.pack(K=K, S=S[0], alpha=1.0, beta=0.2, epsilon=3.0, k=4.0, delta=0.5)


def test_a_bad_flag_is_a_usage_error_not_a_scenario_error(tmp_path):
    import argparse

    from mip_mj.cli import options
    from mip_mj.errors import BadInputError, UsageError

    args = argparse.Namespace(plugin=[], max_memory=0.0, max_log_size=10.0)
    with pytest.raises(UsageError, match="--max-memory"):
        options.apply(args)
    assert issubclass(UsageError, BadInputError) and issubclass(ScenarioError, BadInputError)
    assert issubclass(BadInputError, ValueError) and not issubclass(UsageError, ScenarioError)
    done = subprocess.run([PY, "-m", "mip_mj.sweep", "robustness", "-n", "0", "--out", str(tmp_path / "s")],
                          capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.strip().startswith("error: -n must be")


def test_a_scenario_error_inside_analyze_is_named_once():
    """ScenarioError is a ValueError now: a handler that wraps ValueErrors must not prefix it twice."""
    done = subprocess.run([PY, "-m", "mip_mj.analyze", "disturbance", "--set", "controller.name=h2",
                           "--set", "controller.params={}", "--boundary-layer", "--no-margin"],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.strip().endswith("controller.name: 'h2' has no boundary_layer")
    assert done.stderr.count("disturbance.yaml") == 1, done.stderr


def test_an_import_a_ctrl_c_broke_is_an_interrupt_not_a_failed_run(capsys):
    """A Ctrl-C inside a C extension's import surfaces as ImportError("initialization failed")
    raised from the KeyboardInterrupt (seen importing mujoco): exit 130, "interrupted"."""
    from mip_mj.cli.exit_codes import Exit, command

    @command
    def main(argv):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as e:
            raise ImportError("initialization failed") from e

    assert main([]) == Exit.INTERRUPTED
    assert capsys.readouterr().err.strip() == "interrupted"

    @command
    def other(argv):
        raise ImportError("no module named nothing")

    assert other([]) == Exit.RUN_FAILED
