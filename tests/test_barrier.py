"""The relaxed log barrier as the authors wrote it: value, derivatives on both branches, continuity at zeta."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from htmpc.barrier import relaxed_log_barrier

MU, ZETA = 1e-3, 5e-3


def _functions():
    h = ca.SX.sym("h")
    value, d1, d2 = relaxed_log_barrier(h, MU, ZETA)
    return ca.Function("b", [h], [value, d1, d2])


def _eval(f, h: float) -> tuple[float, float, float]:
    return tuple(float(v) for v in f(h))


@pytest.mark.parametrize("h", [-0.02, -1e-3, 0.0, 2e-3, 4.9e-3, 5.1e-3, 0.01, 0.3, 2.0])
def test_derivatives_match_finite_differences_on_both_branches(h):
    f = _functions()
    step = 1e-7 * max(1.0, abs(h)) if h >= ZETA else 1e-7
    value, d1, d2 = _eval(f, h)
    plus, minus = _eval(f, h + step), _eval(f, h - step)
    assert d1 == pytest.approx((plus[0] - minus[0]) / (2 * step), rel=1e-5, abs=1e-9)
    assert d2 == pytest.approx((plus[1] - minus[1]) / (2 * step), rel=1e-5, abs=1e-6)
    # And the value itself: the formula of REFERENCE.md, branch by branch.
    if h >= ZETA:
        assert value == pytest.approx(-MU * np.log(h), rel=1e-12)
    else:
        x = (h - 2 * ZETA) / ZETA
        assert value == pytest.approx(MU * (0.5 * (x**2 - 1) - np.log(ZETA)), rel=1e-12)


def test_value_slope_and_curvature_are_continuous_at_zeta():
    f = _functions()
    eps = 1e-12
    below, above = _eval(f, ZETA - eps), _eval(f, ZETA)
    assert below[0] == pytest.approx(above[0], abs=1e-12)  # no mu/2 jump (the 1/2 X^2 - 1 variant had one)
    assert above[0] == pytest.approx(-MU * np.log(ZETA), rel=1e-12)
    assert below[1] == pytest.approx(above[1], rel=1e-8)
    assert above[1] == pytest.approx(-MU / ZETA, rel=1e-12)
    assert below[2] == pytest.approx(above[2], rel=1e-8)


def test_barrier_is_convex_and_finite_everywhere():
    f = _functions()
    hs = np.linspace(-1.0, 1.0, 2001)
    values = np.array([_eval(f, h)[0] for h in hs])
    assert np.all(np.isfinite(values))
    assert np.all(np.diff(values, 2) >= -1e-12)
    assert np.all(np.diff(values) <= 1e-15)  # decreasing in h: a larger margin never costs more


def test_symbolic_parameters_give_the_same_values():
    h, mu, zeta = ca.SX.sym("h"), ca.SX.sym("mu"), ca.SX.sym("zeta")
    f = ca.Function("b", [h, mu, zeta], list(relaxed_log_barrier(h, mu, zeta)))
    g = _functions()
    for value in (-0.01, 0.003, 0.2):
        np.testing.assert_allclose([float(v) for v in f(value, MU, ZETA)], _eval(g, value), rtol=1e-14)
