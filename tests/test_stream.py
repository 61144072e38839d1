"""Streamed episodes: the chunk window on both loops gives the same samples as the whole
episode, bit for bit, and stays the size of one chunk."""

import numpy as np
import pytest

from mip_mj.scenario import validate
from mip_mj.scenario.draws import Seeds
from mip_mj.sim import compiled_loop
from mip_mj.sim.episode import Episode
from mip_mj.sim.loop import simulate
from mip_mj.sim.samples import KEPT_FIELDS, WINDOW_FIELDS
from mip_mj.sim.setup import make_controller
from mip_mj.sim.trajectory import ARRAY_FIELDS, Trajectory

MIXED = (  # a pulse off the control grid, wheel noise (drawn in the table or the loop), a yaw impulse
    {"target": "wheel_torque", "shape": "pulse", "magnitude": 0.3, "start": 0.2013, "duration": 0.3},
    {"target": "wheel_torque", "shape": "noise", "magnitude": 0.02, "start": 0.0},
    {"target": "body_torque", "shape": "impulse", "magnitude": 0.002, "start": 1.0005, "axis": "yaw"},
)
STEP_5NM = {"target": "wheel_torque", "shape": "step", "magnitude": 5.0, "start": 0.5}  # a fall at ~1 s
PITCH = ({"target": "body_torque", "shape": "pulse", "magnitude": 0.05, "start": 0.7, "duration": 0.4,
          "axis": "pitch"},)  # state-dependent: always the Python loop


def scenario(controller="h2", disturbances=MIXED, duration=2.5, **sim):
    return validate({"sim": {"duration": duration, **sim}, "controller": {"name": controller},
                     "initial": {"phi": 0.05}, "reference": {"x": {"value": 0.1, "start": 0.4}},
                     "disturbances": list(disturbances), "sensor_noise": {"std": {"phi": 1e-3, "x_dot": 1e-3}}})


def streamed(sc, chunk_seconds):
    """(the chunks a sink received, copied; the streamed result)."""
    chunks = []
    result = simulate(sc, sink=lambda c: chunks.append(c.truncated()), stream=True, chunk_seconds=chunk_seconds)
    return chunks, result


def test_the_sensor_noise_drawn_window_by_window_is_the_whole_episode_draw():
    """What the window relies on: a generator gives the same normals in blocks as in one draw."""
    sensor = Seeds.from_seed(7).sensor
    whole = np.random.default_rng(sensor).standard_normal((2501, 6))
    g = np.random.default_rng(sensor)
    blocks = np.concatenate([g.standard_normal((n, 6)) for n in (300,) * 8 + (101,)])
    assert np.array_equal(whole, blocks)


@pytest.mark.parametrize("loop", ["compiled", "python"])
@pytest.mark.parametrize("case", ["noise+disturbances", "control_delay", "pitch-torque", "fall"])
def test_streamed_chunks_are_the_whole_episode_bit_for_bit(loop, case, monkeypatch):
    sc = {"noise+disturbances": scenario(timestep=0.0005),
          "control_delay": scenario("pid", control_delay=1),
          "pitch-torque": scenario("h2smc", MIXED[:2] + PITCH),
          "fall": scenario("h2smc", (STEP_5NM,))}[case]
    if loop == "python":
        monkeypatch.setenv(compiled_loop.PYTHON_LOOP_ENV, "1")
    expect_compiled = loop == "compiled" and case != "pitch-torque"
    assert (compiled_loop.plan(Episode(sc), make_controller(sc)) is not None) == expect_compiled
    whole = simulate(sc)
    assert whole.status == ("fallen" if case == "fall" else "ok")
    chunks, result = streamed(sc, chunk_seconds=0.3)  # 300 samples: not a divisor of the episode
    assert [c.start for c in chunks] == list(range(0, whole.n, 300)) and all(c.n <= 300 for c in chunks)
    joined = Trajectory.concatenate(chunks)
    for f in ARRAY_FIELDS:
        assert np.array_equal(getattr(joined, f), getattr(whole, f), equal_nan=True), f
    assert (result.status, result.reason, result.n) == (whole.status, whole.reason, whole.n)
    for f in KEPT_FIELDS:  # what the verdict reads, for the whole episode
        assert np.array_equal(getattr(result, f), getattr(whole, f), equal_nan=True), f
    assert not result.whole and all(len(getattr(result, f)) == 0 for f in WINDOW_FIELDS)
    assert whole.whole


def test_an_interrupted_streamed_episode_hands_on_every_sample_once():
    sc = scenario(duration=3.0)
    chunks, calls = [], 0

    def sink(c):
        nonlocal calls
        chunks.append(c.truncated())
        calls += 1
        if calls == 2:
            raise KeyboardInterrupt

    result = simulate(sc, sink=sink, stream=True, chunk_seconds=0.5, keep_on_interrupt=True)
    assert result.status == "interrupted" and result.n == 1000
    whole = simulate(sc)
    joined = Trajectory.concatenate(chunks)
    assert joined.n == 1000 and np.array_equal(joined.qpos, whole.qpos[:1000])


def test_the_window_of_a_long_streamed_episode_stays_one_chunk():
    """120 s at 1 kHz with a sink: the wide arrays hold 1000 rows throughout, t/state/u all."""
    sc = scenario("h2smc", MIXED, duration=120.0)
    seen = []
    record = {}

    def sink(c):
        r = record["traj"]
        seen.append((c.start, c.n, {f: getattr(r, f).shape[0] for f in ARRAY_FIELDS}))
        record["last_pose"] = c.qpos[0].copy()

    result = simulate(sc, sink=sink, stream=True, on_model=lambda m, traj: record.update(traj=traj))
    assert result.status == "ok" and result.n == 120_001 and len(seen) == 121
    for start, n, rows in seen:
        assert n == (1000 if start < 120_000 else 1)
        assert all(rows[f] == 1000 for f in WINDOW_FIELDS) and all(rows[f] == 120_001 for f in KEPT_FIELDS)
    # the window rolled to the last chunk (sample 120 000): its row 0 holds that chunk's first pose
    assert seen[-1][0] == 120_000 and np.array_equal(record["traj"].qpos[0], record["last_pose"])


def test_short_episodes_are_not_windowed_and_the_gym_episode_holds_everything():
    sc = scenario(disturbances=MIXED[:2], duration=0.5)
    chunks, result = streamed(sc, chunk_seconds=1.0)  # one chunk covers the episode: nothing to roll
    assert result.whole and len(chunks) == 1
    ep = Episode(sc)
    assert not ep.streamed and all(len(getattr(ep.traj, f)) == ep.n_ctrl + 1 for f in ARRAY_FIELDS)
    assert ep.apply_at.dtype == bool and ep.apply_at.shape == (ep.n_ctrl,)


def test_preflight_counts_a_streamed_run_by_what_it_keeps_and_an_npz_run_whole():
    from mip_mj import run
    from mip_mj.cli import preflight
    from mip_mj.errors import ScenarioError

    hour = ["disturbance", "--set", "sim.duration=3600", "--max-memory", "1500", "--out", "/nonexistent"]
    sc, _ctrl, _outputs, _analysis = run.prepare(run.parse_args(hour, "run"))  # fits: ~950 MiB estimated
    est = preflight.estimate(sc, streamed=True)
    assert est.memory_b == preflight.BASE_MEMORY_B + 3_600_001 * preflight.STREAMED_PER_SAMPLE_B < 1 << 30
    assert preflight.estimate(sc).memory_b > 3 * (1 << 30)  # held whole (a sweep's episode): refused
    with pytest.raises(ScenarioError, match="MiB of memory"):  # the .npz holds the whole episode
        run.prepare(run.parse_args([*hour, "--npz"], "run"))
    with pytest.raises(ScenarioError, match="MiB of memory"):  # so does --compare
        run.prepare(run.parse_args([*hour, "--compare", "h2,h2smc"], "run"))
