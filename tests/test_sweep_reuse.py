"""A sweep worker's episodes reuse their MjData (mip_mj.sim.setup.DataCache): an episode on
a reused MjData gives the samples a fresh one gives, bit for bit, whatever ran on it before
(another draw, a fall, a MuJoCo divergence), a model of another structure gets its own, and
a batch's episodes each hold their own until they end."""

import mujoco
import numpy as np
import pytest

from mip_mj.robot.plant import MODEL_PATH
from mip_mj.scenario import load
from mip_mj.scenario.draws import episode_params
from mip_mj.sim.episode import Episode
from mip_mj.sim.loop import simulate
from mip_mj.sim.setup import DataCache
from mip_mj.sim.trajectory import ARRAY_FIELDS


def _fresh_state(data, model):
    """Every array and number of ``data`` as a new MjData of ``model`` has them."""
    fresh = mujoco.MjData(model)
    for k in dir(fresh):
        if k.startswith("_"):
            continue
        a, b = getattr(data, k), getattr(fresh, k)
        if isinstance(b, np.ndarray | int | float):
            assert np.array_equal(a, b, equal_nan=True), k


def _same(a, b):
    for k in ARRAY_FIELDS:
        assert np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True), k
    assert (a.status, a.reason, a.n) == (b.status, b.reason, b.n)


@pytest.mark.parametrize("before", ["another draw", "a fall", "a divergence"])
def test_an_episode_on_a_reused_mjdata_is_a_fresh_ones(before):
    sc = load("robustness", ["sim.duration=2", "disturbances.0.start=0.5"])
    cache = DataCache()
    early = ["sim.duration=1", "disturbances.0.start=0.2"]
    spoil = load("robustness", {"another draw": early, "a fall": [*early, "disturbances.0.magnitude=40"],
                                "a divergence": [*early, "initial.phi_dot=1e150"]}[before])
    first = simulate(spoil, episode_params(spoil, 11), seed=11, data_cache=cache)
    if before != "another draw":
        assert first.status in ("fallen", "diverged"), first.status
    [held] = cache.kept
    model = Episode(sc).model
    _fresh_state(cache.take(model), model)  # what the last episode left is gone
    cache.give(held)
    for seed in (3, 4):
        reused = simulate(sc, episode_params(sc, seed), seed=seed, data_cache=cache)
        assert cache.kept == [held]  # the same MjData, taken and given back
        _same(reused, simulate(sc, episode_params(sc, seed), seed=seed))


def test_a_model_of_another_structure_gets_its_own_mjdata(tmp_path):
    sc = load("robustness", ["sim.duration=0.5", "disturbances.0.start=0.2"])
    cache = DataCache()
    ep = Episode(sc, data_cache=cache)
    cache.give(ep.data)
    other = tmp_path / "heavier.xml"
    xml = MODEL_PATH.read_text()
    other.write_text(xml.replace('<geom name="floor"', '<geom name="wall" type="box" size="0.1 0.1 0.1" '
                                 'pos="5 0 0.1"/>\n    <geom name="floor"', 1))
    wider = load("robustness", ["sim.duration=0.5", "disturbances.0.start=0.2", f"robot.model={other}"])
    ep2 = Episode(wider, data_cache=cache)
    assert ep2.data is not ep.data and ep2.model.ngeom == ep.model.ngeom + 1


def test_a_batch_of_episodes_set_up_together_holds_one_mjdata_each_and_gives_each_rows_alone():
    """run_episodes sets up every episode of a batch before the first runs: each has its own
    MjData while it waits, and each row is the row of that episode run alone."""
    from mip_mj.sweep import episode_seeds, task

    sc = load("robustness", ["sim.duration=1.5", "disturbances.0.start=0.5"])
    tasks = [(i, s, None) for i, s in enumerate(episode_seeds(sc.seed, 4))]
    prepared = [task._prepare(sc, *t) for t in tasks]
    held = [p.episode.data for p in prepared]
    assert len({id(d) for d in held}) == 4
    batch = [task._finish(p) for p in prepared]
    alone = [task.run_episode(sc, *t) for t in tasks]
    for row in batch + alone:
        row.pop("wall_s")
    assert batch == alone
    assert all(any(d is k for k in task._DATA.kept) for d in held)  # given back for the next batch


def test_a_worker_forked_after_preload_inherits_the_compiled_loop_loaded():
    """falsify forks its workers after task.preload: the parent holds the compiled loop
    loaded, so a forked worker runs its episode without loading it again (no new signature)."""
    import subprocess
    import sys

    code = ("import multiprocessing as mp, sys\n"
            "from mip_mj.scenario import load\n"
            "from mip_mj.sim import compiled_loop\n"
            "from mip_mj.sweep.task import preload, run_episode\n"
            "sc = load('robustness')\n"
            "assert not compiled_loop.run_chunk.signatures\n"
            "preload(sc)\n"
            "loaded = len(compiled_loop.run_chunk.signatures)\n"
            "def child(q):\n"
            "    run_episode(sc, 1, 7, None)\n"
            "    q.put(len(compiled_loop.run_chunk.signatures))\n"
            "q = mp.get_context('fork').Queue(); p = mp.get_context('fork').Process(target=child, args=(q,))\n"
            "p.start(); n = q.get(); p.join()\n"
            "print(loaded, n)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    loaded, in_child = map(int, done.stdout.split())
    assert loaded >= 1 and in_child == loaded
