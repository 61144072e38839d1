"""Scenario validation and the run command's handling of bad input."""

from pathlib import Path

import pytest

from mip_mj import run, scenario
from mip_mj.errors import ScenarioError

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted((ROOT / "scenarios").glob("*.yaml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_scenarios_validate(path):
    sc = scenario.load(path)
    assert sc.source == str(path)


def _write(tmp_path, text):
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, key, words",
    [
        ("sim: {durration: 3}", "sim.durration", "unknown key"),
        ("bogus: 1", "bogus", "unknown key"),
        ("sim: {duration: -1}", "sim.duration", "greater than 0"),
        ("sim: {duration: .nan}", "sim.duration", "finite"),
        ("sim: {duration: .inf}", "sim.duration", "finite"),
        ("sim: {duration: abc}", "sim.duration", "number"),
        ("sim: {timestep: 0.002, control_period: 0.001}", "sim", "shorter than the timestep"),
        ("disturbances: [{target: wheel_torque, shape: step, magnitude: 1, start: 20}]", "(top level)",
         "before the end"),
        ("disturbances: [{target: wheel_torque, shape: pulse, magnitude: 1, start: 1}]", "disturbances.0", "duration"),
        ("disturbances: [{target: nowhere, shape: step, magnitude: 1, start: 1}]", "disturbances.0.target", "Input"),
        ("robot: {params: {M_b: 0}}", "robot.params.M_b", "greater than 0"),
        ("robot: {params: {mass: 1}}", "robot.params.mass", "Input"),
        ("robot: {randomize: {fraction: 1.5}}", "robot.randomize.fraction", "less than 1"),
        ("initial: {phi: 2.0}", "(top level)", "fall_angle"),
    ],
)
def test_bad_values_name_file_key_and_problem(tmp_path, text, key, words):
    p = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as e:
        scenario.load(p)
    msg = str(e.value)
    assert str(p) in msg and key in msg and words in msg
    assert "Traceback" not in msg


def test_unsafe_yaml_is_refused(tmp_path):
    p = _write(tmp_path, "name: !!python/object/apply:os.system ['echo hi']")
    with pytest.raises(ScenarioError, match="invalid YAML"):
        scenario.load(p)


def test_alias_expansion_is_bounded(tmp_path):
    lines = ['a: &a ["x","x","x","x","x","x","x","x","x","x"]']
    prev = "a"
    for name in "bcdefgh":
        lines.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 10) + "]")
        prev = name
    p = _write(tmp_path, "\n".join(lines))
    with pytest.raises(ScenarioError, match="alias expansion"):
        scenario.load(p)


def test_set_overrides_with_validation(tmp_path):
    src = ROOT / "scenarios" / "disturbance.yaml"
    sc = scenario.load(src, ["sim.duration=60", "controller.params.epsilon=0.9", "disturbances.0.start=5"])
    assert sc.sim.duration == 60.0 and sc.controller.params["epsilon"] == 0.9 and sc.disturbances[0].start == 5
    with pytest.raises(ScenarioError, match=r"sim\.duration"):
        scenario.load(src, ["sim.duration=-3"])
    with pytest.raises(ScenarioError, match=r"key\.path=value"):
        scenario.load(src, ["sim.duration"])


def _main(argv, capsys):
    rc = run.main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_run_bad_input_exits_2_and_writes_nothing(tmp_path, capsys):
    p = _write(tmp_path, "sim: {duration: -1}")
    out = tmp_path / "out"
    rc, _, err = _main([str(p), "--out", str(out)], capsys)
    assert rc == 2 and "sim.duration" in err and "Traceback" not in err
    assert not out.exists()
    rc, _, err = _main([str(tmp_path / "missing.yaml"), "--out", str(out)], capsys)
    assert rc == 2 and "no such file" in err
    p = _write(tmp_path, "controller: {name: h2, params: {nonsense: 1}}")
    rc, _, err = _main([str(p), "--out", str(out)], capsys)
    assert rc == 2 and "controller" in err and "nonsense" in err
    assert not out.exists()


def test_run_writes_unique_files_and_never_overwrites(tmp_path, capsys):
    out = tmp_path / "out"
    argv = [str(ROOT / "scenarios" / "nominal.yaml"), "--out", str(out), "--set", "sim.duration=1",
            "--set", "success.max_settling_time=null", "--set", "success.max_final_position_error=null"]
    rc1, text1, _ = _main(argv, capsys)
    rc2, _, _ = _main(argv, capsys)
    assert rc1 == 0 and rc2 == 0 and "verdict    PASS" in text1
    files = sorted(p.name for p in out.iterdir())
    stems = {f.rsplit(".", 1)[0] for f in files}
    assert len(stems) == 2 and not any(f.startswith(".") for f in files)


def test_the_scenarios_page_example_is_a_valid_scenario_that_runs():
    import re

    import yaml

    from mip_mj.sim.loop import simulate

    block = re.search(r"```yaml\n(.*?)```", (ROOT / "docs" / "scenarios.md").read_text(), re.S).group(1)
    sc = scenario.validate(yaml.safe_load(block), "docs/scenarios.md")
    assert len(sc.disturbances) == 4
    tr = simulate(sc.model_copy(update={"sim": sc.sim.model_copy(update={"duration": 2.0})}))
    assert tr.status == "ok"
