import numpy as np
import pytest

from mip_mj.params import NOMINAL

#: A few ±25 % draws used across the physics tests.
DRAW_SEEDS = (1, 2, 3)


@pytest.fixture(params=("nominal", *DRAW_SEEDS), ids=lambda s: f"params-{s}")
def params(request):
    return NOMINAL if request.param == "nominal" else NOMINAL.randomized(request.param, 0.25)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
