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
