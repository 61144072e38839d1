import numpy as np
import pytest

from mip_mj.robot.linear import coefficients, open_loop_poles, state_space
from mip_mj.robot.paper import PAPER_UNSTABLE_POLE
from mip_mj.robot.params import NOMINAL


def _planar(p):
    """Eqs. 9-10 linearised, solved directly from the 2x2 mass matrix."""
    M = p.M_b + 2 * p.M_w + 2 * p.I_a / p.R**2
    J = p.M_b * p.h**2 + p.I_x
    Mm = np.array([[M, p.M_b * p.h], [p.M_b * p.h, J]])
    Minv = np.linalg.inv(Mm)
    a = Minv @ np.array([0.0, p.M_b * p.g * p.h])  # response to phi
    b = Minv @ np.array([1 / p.R, -1.0])  # response to T = T1 + T2
    return a, b


def test_coefficients_match_the_mass_matrix(params):
    c = coefficients(params)
    a, b = _planar(params)
    assert c.a1 == pytest.approx(a[0], rel=1e-12)
    assert c.a2 == pytest.approx(a[1], rel=1e-12)
    assert c.b1 == pytest.approx(b[0], rel=1e-12)
    assert -c.b5 == pytest.approx(b[1], rel=1e-12)


def test_printed_equations_agree():
    """Eqs. 21-28 as printed (with their shared denominator) give the same numbers."""
    p = NOMINAL
    den = (p.M_b * p.h**2 + p.I_x) * ((p.M_b + 2 * p.M_w) * p.R**2 + 2 * p.I_a) - (p.M_b * p.R * p.h) ** 2
    den22 = ((p.M_b + 2 * p.M_w) * p.R**2 + 2 * p.I_a) * p.I_x + 2 * p.M_b * p.h**2 * (p.M_w * p.R**2 + p.I_a)
    assert den == pytest.approx(den22, rel=1e-12)  # the two denominators are one number
    c = coefficients(p)
    assert c.a1 == pytest.approx(-(p.M_b**2) * p.g * p.R**2 * p.h**2 / den)
    assert c.a2 == pytest.approx((p.M_b * p.R**2 + 2 * p.M_w * p.R**2 + 2 * p.I_a) * p.M_b * p.g * p.h / den22)
    assert c.b1 == pytest.approx(p.R * (p.M_b * p.h**2 + p.M_b * p.h * p.R + p.I_x) / den)
    assert c.b5 == pytest.approx(((p.M_b * p.R**2 + 2 * p.M_w * p.R**2 + 2 * p.I_a) + p.M_b * p.h * p.R) / den22)
    assert c.b3 == pytest.approx(p.l / (p.R * (2 * (p.M_w + p.I_a / p.R**2) * p.l**2 + p.I_z)))


def test_state_space_structure_and_poles():
    A, B = state_space()
    c = coefficients()
    assert A[1, 4] == c.a1 and A[5, 4] == c.a2
    assert np.allclose(B[:, 0], [0, c.b1, 0, c.b3, 0, -c.b5])
    assert np.allclose(B[:, 1], [0, c.b1, 0, -c.b3, 0, -c.b5])
    poles = open_loop_poles()
    assert np.allclose(sorted(poles.real), sorted([0, 0, 0, 0, -np.sqrt(c.a2), np.sqrt(c.a2)]), atol=1e-9)
    # Table 1 gives 12.167 1/s, not the paper's printed 10.9719 (a2 would need to be 120.38)
    assert poles.real.max() == pytest.approx(12.1669, abs=1e-4)
    assert abs(poles.real.max() - PAPER_UNSTABLE_POLE) > 1.0


def test_b5_is_eq_27_as_printed():
    """Eq. 27 as the paper prints it, [M_b R² + 2M_w R² + 2I_a] + M_b h R over
    [(M_b + 2M_w)R² + 2I_a] I_x + 2 M_b h² (M_w R² + I_a), is the b5 used here (no misprint)."""
    from mip_mj.robot.linear import coefficients
    from mip_mj.robot.params import NOMINAL

    for p in (NOMINAL, NOMINAL.randomized(5)):
        num = p.M_b * p.R**2 + 2 * p.M_w * p.R**2 + 2 * p.I_a + p.M_b * p.h * p.R
        den = ((p.M_b + 2 * p.M_w) * p.R**2 + 2 * p.I_a) * p.I_x + 2 * p.M_b * p.h**2 * (p.M_w * p.R**2 + p.I_a)
        assert abs(coefficients(p).b5 - num / den) < 1e-9 * abs(num / den)
