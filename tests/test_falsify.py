"""Worst-case search: its outputs, exit codes, determinism across workers, Ctrl-C, and that
worst.yaml reproduces the worst episode."""

import json

import pytest
from conftest import ROBUSTNESS as SCENARIO
from conftest import csv_rows

from mip_mj import falsify, run
from mip_mj.robot.params import TABLE1
from mip_mj.scenario import load
from mip_mj.sweep.pool import LocalPool, run_pool

#: 5 s episodes (the pulse from 3.0-4.0 s for 0.5-1 s); the position is still away when they end.
SHORT = ["--set", "sim.duration=5.0", "--set", "success.max_final_position_error=null",
         "--set", "sweep.max_p95_settling_time=null",
         "--set", "falsify.ranges={disturbances.0.start: [3.0, 4.0], disturbances.0.duration: [0.5, 1.0]}"]


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    out = tmp_path_factory.mktemp("falsify") / "s1"
    rc = falsify.main([SCENARIO, "--budget", "20", "--seed", "3", "--workers", "1", "--out", str(out), *SHORT])
    return rc, out


def test_falsify_writes_its_files_and_exit_code(searched):
    rc, out = searched
    rows = csv_rows(out / "evaluations.csv")
    record = json.loads((out / "search.json").read_text())
    # 5 analysis points (a quarter of the budget), 14 random corners (10 dimensions + 4), 1 of the Latin hypercube
    assert [int(r["index"]) for r in rows] == list(range(20)) and record["evaluated"] == 20
    assert record["generations"] == 3 and record["stopped"] == "budget"
    failed = [r for r in rows if r["success"] == "False"]
    assert rc == (1 if failed else 0) and record["found_failure"] == bool(failed)
    nominal = load(SCENARIO).base_params()
    for r in rows:  # inside the box
        assert all(abs(float(r[k]) / getattr(nominal, k) - 1) <= 0.25 + 1e-12 for k in TABLE1)
    # the random corners: every parameter at an end of the box, in both directions
    ends = [[round(float(r[k]) / getattr(nominal, k) - 1, 12) for k in TABLE1] for r in rows[5:19]]
    assert {v for e in ends for v in e} == {-0.25, 0.25}
    assert all(len({e[j] for e in ends}) == 2 for j in range(len(TABLE1)))
    # the analysis' least stable corners come first, in the order of their stability robustness
    first = [float(r["robustness_stability"]) for r in rows[:5]]
    assert first == sorted(first) and first[0] <= min(float(r["robustness_stability"]) for r in rows)
    assert set(record["closest_by_objective"]) >= {"tilt", "oscillation", "stability", "sweep_tilt", "margin"}
    assert record["worst"]["margin"] == min(float(r["margin"]) for r in rows)
    assert (out / "convergence.png").stat().st_size > 0


def test_worst_yaml_reproduces_the_worst_episode(searched, tmp_path, capsys):
    out = searched[1]
    record = json.loads((out / "search.json").read_text())
    row = csv_rows(out / "evaluations.csv")[record["worst"]["index"]]
    rc = run.main([str(out / "worst.yaml"), "--json", "--no-mcap", "--no-rerun", "--out", str(tmp_path)])
    rec = json.loads(capsys.readouterr().out)
    assert rc == (0 if row["success"] == "True" else 1)
    assert rec["margin"] == float(row["margin"]) and rec["margin"] == record["worst"]["margin"]
    assert all(rec["params"][k] == float(row[k]) for k in TABLE1)
    assert rec["metrics"]["chattering"] == float(row["chattering"])
    values = record["worst"]["factors"]  # the searched scenario values are in worst.yaml too
    sc = load(str(out / "worst.yaml"))
    assert sc.disturbances[0].start == values["disturbances.0.start"]
    assert sc.disturbances[0].duration == values["disturbances.0.duration"]


def test_workers_do_not_change_the_search(searched, tmp_path):
    out = tmp_path / "s2"
    falsify.main([SCENARIO, "--budget", "20", "--seed", "3", "--workers", "2", "--out", str(out), *SHORT])
    assert (out / "evaluations.csv").read_text() == (searched[1] / "evaluations.csv").read_text()
    assert (out / "worst.yaml").read_text() == (searched[1] / "worst.yaml").read_text()


def test_no_failure_within_the_budget_exits_0(tmp_path):
    # ±1 % around the nominal robot: the design holds everywhere in it
    rc = falsify.main([SCENARIO, "--budget", "3", "--workers", "1", "--out", str(tmp_path / "ok"), *SHORT,
                       "--set", "sweep.fraction=0.01"])
    record = json.loads((tmp_path / "ok" / "search.json").read_text())
    assert rc == 0 and not record["found_failure"] and record["worst"]["margin"] > 0


def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys):
    assert falsify.main(["nominal", "--out", str(tmp_path / "a")]) == 2  # no box: no sweep, no randomize
    assert "no box to search" in capsys.readouterr().err
    assert falsify.main([SCENARIO, "--budget", "0", "--out", str(tmp_path / "b")]) == 2
    assert falsify.main([SCENARIO, "--set", "sweep.fraction=0", "--out", str(tmp_path / "c")]) == 2
    assert falsify.main([SCENARIO, "--set", "falsify.ranges={initial.phy: [0, 1]}", "--out", str(tmp_path / "d")]) == 2
    assert "falsify.ranges.initial.phy" in capsys.readouterr().err
    assert falsify.main([SCENARIO, "--set", "falsify.ranges={initial.phi: [0.1, -0.1]}", "--out",
                         str(tmp_path / "e")]) == 2
    assert not any((tmp_path / d).exists() for d in "abcde")


def test_ctrl_c_keeps_what_was_evaluated(tmp_path, monkeypatch):
    real = LocalPool.run

    def interrupted_after_two(pool, tasks, timeout):
        for i, row in enumerate(real(pool, tasks, timeout)):
            if i == 2:
                raise KeyboardInterrupt
            yield row

    monkeypatch.setattr(LocalPool, "run", interrupted_after_two)
    out = tmp_path / "i"
    assert falsify.main([SCENARIO, "--budget", "10", "--workers", "1", "--out", str(out), *SHORT]) == 130
    # budget 10: the analysis' 2 points (10 // 4) finish, the random corners are stopped after 2
    assert len(csv_rows(out / "evaluations.csv")) == 4
    assert json.loads((out / "search.json").read_text())["stopped"] == "interrupted"
    assert (out / "worst.yaml").exists()


def _small_region(tmp_path, name, *extra):
    """H₂-SMC just under its Schur boundary layer: the analysis calls 4 of the 256 corners unstable."""
    out = tmp_path / name
    rc = falsify.main([SCENARIO, "--budget", "16", "--workers", "2", "--out", str(out), "--stop-at-failure",
                       "--set", "controller.params.boundary_layer=0.0099", "--set", "falsify=null", *extra])
    return rc, json.loads((out / "search.json").read_text())


def test_a_small_failure_region_is_found_from_the_analysis_and_the_search_stops_there(tmp_path):
    rc, record = _small_region(tmp_path, "guided")
    assert rc == 1 and record["found_failure"] and record["stopped"] == "failure"
    assert record["first_failure_phase"] == "analysis" and record["episodes_to_first_failure"] <= 4
    assert record["closest_by_objective"]["stability"]["value"] < 0  # its own loop is unstable


def test_the_sweep_thresholds_are_failures_for_the_search_as_for_the_sweep(tmp_path):
    # every robot tilts ~5.1-5.4 deg under the pulse: a 4 deg p95 bound fails the sweep, and the search
    rc, record = _small_region(tmp_path, "bound", "--set", "controller.params.boundary_layer=0.021",
                               "--set", "sweep.max_p95_abs_phi_deg=4.0", "--no-analysis")
    assert rc == 1 and record["closest_by_objective"]["sweep_tilt"]["value"] < 0
    assert record["worst"]["success"]  # every requirement of the episode holds: the threshold alone fails it


def test_one_set_of_workers_serves_every_generation_and_a_left_run_forks_new_ones():
    sc = load(SCENARIO, ["sim.duration=2.0", "disturbances.0.start=1.0"])
    tasks = [(i, sc.seed, {"M_b": 1.0 + 0.05 * i}) for i in range(6)]
    expected = sorted(run_pool(sc, tasks, 2, 60.0), key=lambda r: r["index"])
    with LocalPool(sc, 2) as pool:
        first = sorted(pool.run(tasks[:3], 60.0), key=lambda r: r["index"])
        pids = [w.proc.pid for w in pool.pool.workers]
        second = sorted(pool.run(tasks[3:], 60.0), key=lambda r: r["index"])
        assert [w.proc.pid for w in pool.pool.workers] == pids  # the same processes
        left = pool.run(tasks, 60.0)
        next(left)
        left.close()  # left before its last row (a Ctrl-C): those workers are killed
        assert pool.pool is None
        again = sorted(pool.run(tasks[:3], 60.0), key=lambda r: r["index"])
    assert pool.pool is None
    strip = ("wall_s",)
    same = [{k: v for k, v in r.items() if k not in strip} for r in first + second]
    assert same == [{k: v for k, v in r.items() if k not in strip} for r in expected]
    assert [{k: v for k, v in r.items() if k not in strip} for r in again] == same[:3]
