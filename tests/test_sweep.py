"""Robustness sweeps: determinism across workers and executors, designs, resume, failures."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import csv_rows, registered

from mip_mj import controllers, run, sweep
from mip_mj.robot.params import TABLE1
from mip_mj.scenario import Sweep, load
from mip_mj.verdict.outcome import REQUIREMENTS

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = str(ROOT / "scenarios" / "robustness.yaml")
SHORT = ["--set", "sim.duration=5.5", "--set", "sweep.keep_worst=1"]


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "w1"
    rc = sweep.main([SCENARIO, "-n", "4", "--workers", "1", "--out", str(out), *SHORT])
    return rc, out


def test_sweep_writes_its_files(serial):
    rc, out = serial
    assert rc in (0, 1)
    rows = csv_rows(out / "results.csv")
    assert [int(r["index"]) for r in rows] == [0, 1, 2, 3]
    assert set(TABLE1) | {"seed", "success", "reason", "phi_settling_time"} <= set(rows[0])
    for r in rows:  # a robustness value per requirement, the margin their minimum; the controller's every parameter
        values = [float(r[f"robustness_{k}"]) for k in REQUIREMENTS if r[f"robustness_{k}"] != ""]
        assert {"fall", "tilt", "stability"} <= {k for k in REQUIREMENTS if r[f"robustness_{k}"] != ""}
        assert float(r["margin"]) == min(values)
        assert json.loads(r["controller_params"])["boundary_layer"] == 0.021
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 4 and summary["complete"]
    assert (out / "histograms.png").stat().st_size > 0 and (out / "success_over_parameters.png").exists()
    assert len(list((out / "worst").glob("*.mcap"))) == 1 and len(list((out / "worst").glob("*.rrd"))) == 1
    for r in rows:  # every drawn parameter stays inside ±25 %
        nominal = load(SCENARIO).base_params()
        for k in TABLE1:
            assert abs(float(r[k]) / getattr(nominal, k) - 1) <= 0.25 + 1e-12


def test_workers_do_not_change_results(serial, tmp_path):
    out = tmp_path / "w2"
    sweep.main([SCENARIO, "-n", "4", "--workers", "2", "--out", str(out), *SHORT])
    assert (out / "results.csv").read_text() == (serial[1] / "results.csv").read_text()


def test_a_uniform_episode_is_the_run_command_with_its_seed(serial, tmp_path, capsys):
    row = csv_rows(serial[1] / "results.csv")[2]
    rc = run.main([SCENARIO, "--seed", row["seed"], "--json", "--no-mcap", "--no-rerun", "--out", str(tmp_path),
                   "--set", "sim.duration=5.5"])
    rec = json.loads(capsys.readouterr().out)
    assert rc in (0, 1)
    assert all(rec["params"][k] == float(row[k]) for k in TABLE1)
    assert rec["metrics"]["max_abs_phi_deg"] == float(row["max_abs_phi_deg"])


def test_episode_seeds_do_not_depend_on_n():
    assert sweep.episode_seeds(7, 4) == sweep.episode_seeds(7, 9)[:4]
    assert len(set(sweep.episode_seeds(7, 100))) == 100


def test_corner_and_latin_hypercube_designs():
    names = ("M_b", "h", "R")
    corners = sweep.design(Sweep(method="corners", names=names, fraction=0.2), 0, 8)
    got = {tuple(round(c[n], 12) for n in names) for c in corners}
    assert got == {(a, b, c) for a in (0.8, 1.2) for b in (0.8, 1.2) for c in (0.8, 1.2)}
    lhs = sweep.design(Sweep(method="lhs", names=names, fraction=0.25), 3, 10)
    for n in names:  # one sample in each of the 10 strata of every parameter
        v = np.array([row[n] for row in lhs])
        assert sorted(np.floor((v - 0.75) / 0.05).astype(int)) == list(range(10))
    assert lhs == sweep.design(Sweep(method="lhs", names=names, fraction=0.25), 3, 10)


def test_the_latin_hypercube_is_scipys():
    from scipy.stats import qmc

    from mip_mj.sweep.designs import latin_hypercube

    if not isinstance(qmc.LatinHypercube(d=1, seed=0).rng, np.random.Generator):
        pytest.skip("this scipy seeds its LatinHypercube with a RandomState (before scipy's SPEC 7 seeding)")
    for n, d, seed in ((16, 4, 2025), (100, 7, 0), (1, 1, 5), (192, 9, 123456)):
        assert np.array_equal(latin_hypercube(n, d, seed), qmc.LatinHypercube(d=d, seed=seed).random(n))


def test_resume_continues_and_refuses_a_foreign_folder(serial, tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    # a sweep that was interrupted after two episodes: its config and progress file
    (out / "sweep.json").write_text((serial[1] / "sweep.json").read_text())
    lines = (serial[1] / "episodes.jsonl").read_text().splitlines()
    done = sorted(lines, key=lambda s: json.loads(s)["index"])[:2]
    (out / "episodes.jsonl").write_text("\n".join(done) + "\n{\"index\": 3, \"cut by a ki")
    assert sweep.main([SCENARIO, "-n", "4", "--workers", "1", "--out", str(out), *SHORT]) == 2  # no --resume
    sweep.main([SCENARIO, "-n", "4", "--workers", "1", "--out", str(out), "--resume", *SHORT])
    strip = lambda rows: [{k: v for k, v in r.items()} for r in rows]  # noqa: E731
    assert strip(csv_rows(out / "results.csv")) == strip(csv_rows(serial[1] / "results.csv"))
    assert sweep.main([SCENARIO, "-n", "5", "--out", str(out), "--resume", *SHORT]) == 2  # a different sweep


class Raises(controllers.Controller):
    def __call__(self, t, x, r):
        if t > 0.1:
            raise RuntimeError("boom")
        return np.zeros(2)


def test_an_episode_that_raises_is_a_recorded_failure(tmp_path):
    with registered({"test_raises": Raises}):
        _episode_that_raises(tmp_path)


def _episode_that_raises(tmp_path):
    out = tmp_path / "e"
    rc = sweep.main([SCENARIO, "-n", "2", "--workers", "1", "--out", str(out), *SHORT,
                     "--set", "controller.name=test_raises", "--set", "controller.params={}"])
    rows = csv_rows(out / "results.csv")
    assert rc == 1 and len(rows) == 2
    assert all(r["status"] == "error" and "boom" in r["reason"] and r["success"] == "False" for r in rows)


def test_bad_input_exits_2(tmp_path):
    assert sweep.main([SCENARIO, "-n", "0", "--out", str(tmp_path / "x")]) == 2
    assert sweep.main([SCENARIO, "--set", "sweep.method=grid", "--out", str(tmp_path / "y")]) == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_ray_executor_matches_local(serial, tmp_path):
    ray = pytest.importorskip("ray")
    out = tmp_path / "ray"
    try:
        sweep.main([SCENARIO, "-n", "4", "--executor", "ray", "--out", str(out), *SHORT])
    finally:
        ray.shutdown()
    assert (out / "results.csv").read_text() == (serial[1] / "results.csv").read_text()


def test_design_episodes_keep_the_controller_on_the_nominal_model():
    """A corner runs the scaled robot, but its controller is still designed on the nominal:
    it must not know the draw."""
    from mip_mj.sim.setup import make_controller

    sc = load(SCENARIO)
    factors = dict.fromkeys(TABLE1, 1.25)
    ep, params = sweep.episode_scenario(sc, Sweep(method="corners"), 5, factors)
    assert params.M_b == pytest.approx(1.25 * sc.base_params().M_b)
    assert np.allclose(make_controller(ep).K, make_controller(sc).K)


def test_a_written_episode_reproduces_its_row_exactly(serial, tmp_path, capsys):
    """--write-scenario: robot.params = the draw, randomize null, the design stated, the seed
    fixed; `run` on it gives the row's metrics and margin bit for bit."""
    rows = csv_rows(serial[1] / "results.csv")
    assert sweep.main([SCENARIO, "-n", "4", "--write-scenario", "2", *SHORT]) == 0
    path = tmp_path / "episode2.yaml"
    path.write_text(capsys.readouterr().out)
    sc = load(path)
    assert sc.robot.randomize is None and sc.sweep is None and sc.seed == int(rows[2]["seed"])
    assert sc.design_params() == load(SCENARIO).base_params()
    rc = run.main([str(path), "--json", "--no-mcap", "--no-rerun", "--out", str(tmp_path)])
    rec = json.loads(capsys.readouterr().out)
    assert rc == (0 if rows[2]["success"] == "True" else 1)
    assert all(rec["params"][k] == float(rows[2][k]) for k in TABLE1)
    assert rec["margin"] == float(rows[2]["margin"])
    for k in sweep.METRIC_KEYS:
        assert rec["metrics"][k] == (None if rows[2][k] == "" else float(rows[2][k])), k
    assert sweep.main([SCENARIO, "-n", "4", "--write-scenario", "4", *SHORT]) == 2  # no such episode


def test_margins_rank_the_worst_episodes(serial):
    rows = csv_rows(serial[1] / "results.csv")
    summary = json.loads((serial[1] / "summary.json").read_text())
    margins = [float(r["margin"]) for r in rows]
    assert summary["min_margin"] == min(margins)
    assert summary["worst"][0]["margin"] == min(margins)
    assert all((float(r["margin"]) >= 0) == (r["success"] == "True") for r in rows)
    assert len(list((serial[1] / "worst").glob("*.yaml"))) == 1  # the worst episode, as a scenario


def test_the_margin_and_chattering_thresholds():
    rows = [{"index": i, "seed": i, "success": m >= 0, "status": "ok", "margin": m, "chattering": c,
             "max_abs_phi_deg": 1.0, "position_settling_time": 1.0, "phi_settling_time": 1.0, "reason": ""}
            for i, (m, c) in enumerate([(0.5, 1.0), (0.2, 2.0), (0.9, 0.5)])]
    s = sweep.summarize(rows, Sweep(min_margin=0.25, max_p95_chattering=3.0), 3)
    assert s.thresholds["min_margin"].to_json() == {"value": 0.2, "limit": 0.25, "pass": False}
    assert s.thresholds["p95_chattering"].to_json() == {"value": 2.0, "limit": 3.0, "pass": True}
    assert not s.passed and not s.to_json()["pass"] and [w["index"] for w in s.worst] == [1, 0, 2]


def test_a_fall_that_chattered_counts_as_a_fall_not_a_limit_cycle():
    base = {"seed": 0, "max_abs_phi_deg": 1.0, "position_settling_time": 1.0, "phi_settling_time": 1.0}
    rows = [{**base, "index": 0, "success": False, "status": "fallen", "margin": -1.5, "chattering": 600.0,
             "reason": "fallen: ...; limit cycle: chattering 600 N·m/s > 10 N·m/s"},
            {**base, "index": 1, "success": False, "status": "ok", "margin": -0.98, "chattering": 500.0,
             "reason": "limit cycle: chattering 500 N·m/s > 10 N·m/s"},
            {**base, "index": 2, "success": True, "status": "ok", "margin": 0.9, "chattering": 0.5, "reason": ""}]
    s = sweep.summarize(rows, Sweep(), 3)
    assert (s.falls, s.limit_cycles, s.success_rate) == (1, 1, 1 / 3)


class Counting(controllers.lookup("h2")):
    """A plug-in controller (not a built-in): must be designed afresh for every episode."""


@pytest.mark.parametrize("name", ["ibsmc", "pid", "h2smc"])
def test_a_controller_designed_once_per_worker_runs_each_episode_as_a_fresh_design(name):
    """The sweep designs a built-in controller once per process and resets it before each
    episode: an episode run after another (integrators dirtied) gives the row of a fresh design."""
    from mip_mj.sweep import task

    sc = load(SCENARIO, [f"controller.name={name}", "controller.params={}", "sim.duration=5.5"])
    seeds = sweep.episode_seeds(sc.seed, 2)
    task.forget_designs()
    first = sweep.run_episode(sc, 0, seeds[0], None)
    reused = sweep.run_episode(sc, 1, seeds[1], None)
    ep, _ = sweep.episode_scenario(sc, Sweep(), seeds[1], None)
    assert task.designed(ep) is task.designed(ep)  # the same object served both episodes
    task.forget_designs()
    fresh = sweep.run_episode(sc, 1, seeds[1], None)
    for row in (first, reused, fresh):
        row.pop("wall_s")
    assert reused == fresh and reused != first


def test_a_plugin_controller_is_designed_for_every_episode():
    from mip_mj.sweep import task

    with registered({"test_counting": Counting}):
        sc = load(SCENARIO, ["controller.name=test_counting", "controller.params={}"])
        ep, _ = sweep.episode_scenario(sc, Sweep(), 1, None)
        assert task.designed(ep) is not task.designed(ep)


#: ``python -m mip_mj.sweep`` that says whether its worst episodes were logged by a second process.
SAYS_HOW_WORST_WAS_LOGGED = """
import sys
from mip_mj.sweep import command, worst_logs
made = worst_logs.Background.__init__

def said(self, *args):
    print("worst logged beside the figures", file=sys.stderr)
    made(self, *args)

worst_logs.Background.__init__ = said
sys.exit(command.main(sys.argv[1:]))
"""


def test_the_worst_episodes_logged_beside_the_figures_are_the_same_logs(tmp_path):
    """worst/ written by a second process while the figures are drawn holds the scenarios and
    the logged messages of worst/ written after them, in the sweep's own process."""
    import os
    import subprocess
    import sys

    from mip_mj.logs import mcap as mcap_log

    for name, extra in (("beside", {}), ("after", {"MIP_MJ_LOGS_IN_PROCESS": "1"})):
        done = subprocess.run([sys.executable, "-c", SAYS_HOW_WORST_WAS_LOGGED, "robustness", "-n", "6",
                               "--workers", "2", "--set", "sim.duration=5", "--out", str(tmp_path / name)],
                              capture_output=True, text=True, env={**os.environ, **extra}, timeout=600)
        assert done.returncode in (0, 1), done.stderr[-2000:]
        assert ("worst logged beside the figures" in done.stderr) == (name == "beside"), done.stderr[-2000:]
    beside, after = (tmp_path / "beside" / "worst", tmp_path / "after" / "worst")
    scenarios = sorted(p.name for p in beside.glob("*.yaml"))
    assert len(scenarios) == 3 and scenarios == sorted(p.name for p in after.glob("*.yaml"))
    for s in scenarios:
        assert (beside / s).read_text().splitlines()[1:] == (after / s).read_text().splitlines()[1:]
        stem = s.removesuffix(".yaml")
        a, b = (mcap_log.read(next(folder.glob(f"{stem}_*.mcap"))) for folder in (beside, after))
        assert a.complete and b.complete and set(a.topics) == set(b.topics)
        for topic in a.topics:
            for k in a.topics[topic]:
                assert np.array_equal(a.topics[topic][k], b.topics[topic][k], equal_nan=True), (topic, k)
        assert next(beside.glob(f"{stem}_*.rrd")).stat().st_size > 1000
    summary = json.loads((tmp_path / "beside" / "summary.json").read_text())
    assert len(summary["worst_logs"]) == 9 and len(summary["figures"]) == 2


BREAKS_WORST = """
import sys
from mip_mj.sweep import command, worst_logs
real = worst_logs.log_worst

def broken(sc, rows, sweep, master, n, folder):  # worst/ cannot be made: a file stands there
    folder.parent.mkdir(parents=True, exist_ok=True)
    folder.write_text("not a folder")
    return real(sc, rows, sweep, master, n, folder)

worst_logs.log_worst = broken
sys.exit(command.main(sys.argv[1:]))
"""


@pytest.mark.parametrize("extra", [{}, {"MIP_MJ_LOGS_IN_PROCESS": "1"}], ids=["beside", "after"])
def test_a_failing_worst_log_fails_the_sweep_alike_either_way(tmp_path, extra):
    import os
    import subprocess
    import sys

    out = tmp_path / "o"
    done = subprocess.run([sys.executable, "-c", BREAKS_WORST, "robustness", "-n", "4", "--workers", "2",
                           "--set", "sim.duration=5", "--out", str(out)], capture_output=True, text=True,
                          env={**os.environ, **extra}, timeout=600)
    assert done.returncode == 3 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines()[-1] == (f"error: FileExistsError: [Errno 17] File exists: "
                                                    f"'{out / 'worst'}' (--debug shows the traceback)")
    assert (out / "results.csv").exists()
