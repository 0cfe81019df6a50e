"""Relaxed log barrier for soft inequality constraints h >= 0.

B(h) = -mu log h                                          for h >= zeta
B(h) = mu (1/2 (((h - 2 zeta)/zeta)^2 - 1) - log zeta)    for h <  zeta

This is the branch as the authors wrote it (REFERENCE.md "HTMPC settings": 1/2 (X^2 - 1), not
1/2 X^2 - 1, which would jump by mu/2 at zeta). With X = (h - 2 zeta)/zeta = -1 at h = zeta both branches
give -mu log zeta, slope -mu/zeta and curvature mu/zeta^2: the barrier is convex, C^2 at zeta and finite
for every h, so an infeasible state never makes the problem undefined.
"""

from __future__ import annotations

import casadi as ca


def relaxed_log_barrier(h: ca.SX, mu: ca.SX | float, zeta: ca.SX | float) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Elementwise value, first and second derivative of the relaxed barrier at ``h``.

    ``mu`` (weight) and ``zeta`` (switching point, > 0) may be symbolic parameters.
    """
    inside = h >= zeta
    h_safe = ca.fmax(h, zeta)  # keeps log and 1/h finite on the branch that is not taken
    x = (h - 2 * zeta) / zeta
    value = ca.if_else(inside, -mu * ca.log(h_safe), mu * (0.5 * (x**2 - 1) - ca.log(zeta)))
    d1 = ca.if_else(inside, -mu / h_safe, mu * (h - 2 * zeta) / zeta**2)
    d2 = ca.if_else(inside, mu / h_safe**2, mu / zeta**2)
    return value, d1, d2
