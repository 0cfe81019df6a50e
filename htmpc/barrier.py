"""Relaxed log barrier for soft inequality constraints h >= 0.

B(h) = -mu log h                                  for h >= zeta
B(h) = mu (1/2 ((h - 2 zeta)/zeta)^2 - 1 - log zeta)  for h <  zeta

It is convex and C^1 at h = zeta, finite for every h, so an infeasible state never makes the problem
undefined (REFERENCE.md, "Soft constraints").
"""

from __future__ import annotations

import casadi as ca


def relaxed_log_barrier(h: ca.SX, mu: ca.SX | float, zeta: ca.SX | float) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Elementwise value, first and second derivative of the relaxed barrier at ``h``.

    ``mu`` (weight) and ``zeta`` (switching point, > 0) may be symbolic parameters.
    """
    inside = h >= zeta
    h_safe = ca.fmax(h, zeta)  # keeps log and 1/h finite on the branch that is not taken
    value = ca.if_else(
        inside, -mu * ca.log(h_safe), mu * (0.5 * ((h - 2 * zeta) / zeta) ** 2 - 1 - ca.log(zeta))
    )
    d1 = ca.if_else(inside, -mu / h_safe, mu * (h - 2 * zeta) / zeta**2)
    d2 = ca.if_else(inside, mu / h_safe**2, mu / zeta**2)
    return value, d1, d2
