"""The compiled loop's cache folder follows every source its machine code is built from."""

import numba

from mip_mj import numba_cache


def test_the_cache_folder_is_keyed_on_every_inlined_source():
    texts = [numba_cache._origin(m).read_bytes() for m in numba_cache.SOURCES]
    assert all(b"def " in t for t in texts)  # the real files, kernels included
    key = numba_cache.source_hash(texts)
    assert numba_cache.CACHE_DIR.endswith(f"numba-{key}")
    for i in range(len(texts)):  # an edit in any of them (a kernel inlined into run_chunk too) is a new folder
        edited = [t + b"#" if j == i else t for j, t in enumerate(texts)]
        assert numba_cache.source_hash(edited) != key
    assert numba_cache.source_hash([texts[0] + texts[1], b""]) != numba_cache.source_hash(texts[:2])


def test_only_the_projects_functions_are_cached_there(tmp_path):
    from mip_mj.controllers import kernels
    from mip_mj.sim import compiled_loop

    for fn in (compiled_loop.run_chunk, kernels.control):  # the dispatchers' cache folder
        assert fn._cache._cache_path.startswith(numba_cache.CACHE_DIR)
    assert numba.config.CACHE_DIR != numba_cache.CACHE_DIR  # numba's setting for a user's own code is left alone
    own = numba.njit(cache=True)(lambda x: x + 1)
    assert not own._cache._cache_path.startswith(numba_cache.CACHE_DIR)


def test_a_cached_load_skips_the_registries_and_runs_the_same_episode():
    """A fresh process loads the cached loop without numba's registry refresh (no numba.np
    implementation module imported) and simulates the samples this process simulates."""
    import subprocess
    import sys

    import numpy as np

    from mip_mj.scenario import load
    from mip_mj.sim.loop import simulate

    here = simulate(load("disturbance", ["sim.duration=1.5", "disturbances.0.start=0.5"]))  # cached, if not yet
    code = ("import sys; from mip_mj.scenario import load; from mip_mj.sim.loop import simulate; "
            "t = simulate(load('disturbance', ['sim.duration=1.5', 'disturbances.0.start=0.5'])); "
            "sys.stdout.buffer.write(t.state[:t.n].tobytes()); "
            "print('numba.np.arraymath' in sys.modules, file=sys.stderr)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True)
    assert r.returncode == 0, r.stderr.decode()
    assert r.stderr.decode().strip().splitlines()[-1] == "False"
    assert np.array_equal(np.frombuffer(r.stdout, np.float64).reshape(-1, 6), here.state[:here.n])


def test_a_load_that_fails_without_the_refresh_takes_numbas_own(monkeypatch):
    calls = []

    def own(cache, sig, ctx):
        calls.append(sig)
        return "numba's"

    def failing(ctx):
        raise RuntimeError("no runtime")

    monkeypatch.setattr(numba_cache, "_numba_load_overload", own)
    monkeypatch.setattr(numba_cache.rtsys, "initialize", failing)
    assert numba_cache.load_overload(object(), "sig", None) == "numba's" and calls == ["sig"]
