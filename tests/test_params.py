import math

import numpy as np
import pytest

from mip_mj.robot.params import NOMINAL, TABLE1, MipParams


def test_nominal_is_table1():
    assert (NOMINAL.M_b, NOMINAL.M_w, NOMINAL.h, NOMINAL.R, NOMINAL.l) == (0.502, 0.054, 0.31, 0.065, 0.18)
    assert (NOMINAL.I_x, NOMINAL.I_z, NOMINAL.I_a, NOMINAL.g) == (9.1196e-4, 6.693e-3, 2.851585e-5, 9.81)
    assert NOMINAL.roll_inertia == pytest.approx(NOMINAL.I_x + NOMINAL.I_z)


def test_same_seed_same_draw_different_seed_differs():
    a, b, c = NOMINAL.randomized(7), NOMINAL.randomized(7), NOMINAL.randomized(8)
    assert a == b
    assert a != c


@pytest.mark.parametrize("fraction", [0.1, 0.25])
def test_draws_stay_inside_the_band_and_cover_it(fraction):
    ratios = np.array(
        [[getattr(NOMINAL.randomized(s, fraction), n) / getattr(NOMINAL, n) for n in TABLE1] for s in range(200)]
    )
    assert ratios.min() >= 1 - fraction and ratios.max() <= 1 + fraction
    # independent uniform: each parameter spreads over most of the band, uncorrelated
    assert np.all(ratios.max(0) - ratios.min(0) > 1.8 * fraction)
    corr = np.corrcoef(ratios.T) - np.eye(len(TABLE1))
    assert np.abs(corr).max() < 0.25


def test_draw_returns_full_set_and_keeps_g():
    p = NOMINAL.randomized(3, names=("M_b",))
    assert p.g == NOMINAL.g and p.h == NOMINAL.h and p.M_b != NOMINAL.M_b
    assert set(p.as_dict()) == set(TABLE1) | {"g", "I_y"}


def test_scaled():
    p = NOMINAL.scaled({"M_b": 1.25, "I_x": 0.75})
    assert p.M_b == pytest.approx(0.6275) and p.I_x == pytest.approx(0.75 * 9.1196e-4)
    with pytest.raises(ValueError, match="unknown parameter"):
        NOMINAL.scaled({"mass": 2})


@pytest.mark.parametrize("bad", [{"M_b": -1.0}, {"h": math.nan}, {"R": 0.0}, {"I_y": 1.0}])
def test_invalid_parameters_are_refused(bad):
    with pytest.raises(ValueError):
        MipParams(**bad)


def test_roll_inertia_stays_valid_under_draws():
    for s in range(100):
        p = NOMINAL.randomized(s)
        a, b, c = p.roll_inertia, p.I_x, p.I_z
        assert a <= b + c + 1e-15 and b <= a + c and c <= a + b
