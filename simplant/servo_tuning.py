"""Gains of the integrated-velocity servos, scaled so that every DoF responds alike.

Each servo applies f = kp (s - q) - kv qdot with the setpoint s integrating the commanded velocity.
For a DoF of inertia m (the joint-space mass matrix diagonal at a reference configuration) the choice
kp = m wn^2 and kv = 2 zeta wn m gives velocity tracking with natural frequency wn [rad/s] and
damping ratio zeta, from the 170 kg base to the 0.2 kg wrist.

The base drive force is limited to ``FORCE_HEADROOM`` times what its acceleration limit needs, so a
blocked base pushes like a motor-limited Ridgeback, not with unbounded force. (The arm torques are
limited in the model by the URDF efforts.)
"""

import mujoco
import numpy as np
from numpy.typing import NDArray

FORCE_HEADROOM = 2.0
"""Base drive force limit over inertia x acceleration limit [-]: margin for the servo's own transient."""


def tune_servos(
    model: mujoco.MjModel,
    q_ref: NDArray[np.float64],
    frequency_rad_s: float,
    damping_ratio: float,
    base_acceleration_limits: NDArray[np.float64],
) -> None:
    """Write kp [N/m or N m/rad], kv [N s/m or N m s/rad] and the base force limits into ``model``.

    q_ref: configuration where the inertias are evaluated [m, rad], the model's qpos order; the first
    ``len(base_acceleration_limits)`` servos drive the base [m/s^2 or rad/s^2].
    """
    data = mujoco.MjData(model)
    data.qpos[:] = q_ref
    mujoco.mj_forward(model, data)
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    inertia = np.diag(mass_matrix)[model.jnt_dofadr[model.actuator_trnid[:, 0]]]
    kp = inertia * frequency_rad_s**2
    kv = 2.0 * damping_ratio * frequency_rad_s * inertia
    model.actuator_gainprm[:, 0] = kp
    model.actuator_biasprm[:, 1] = -kp
    model.actuator_biasprm[:, 2] = -kv
    base = slice(0, len(base_acceleration_limits))
    force_limit = FORCE_HEADROOM * inertia[base] * np.asarray(base_acceleration_limits)
    model.actuator_forcelimited[base] = True
    model.actuator_forcerange[base] = np.column_stack([-force_limit, force_limit])
