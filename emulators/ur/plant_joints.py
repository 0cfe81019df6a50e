"""A :class:`JointSource` fed by the simulated plant over the bus: the emulated controller moves simplant's arm.

Each control tick, ``advance`` publishes the joint speeds the running program commands on ``plant/cmd/arm``
(as the ``sim`` backend of the UR10 driver does) and returns the newest ``plant/state/arm`` reading as the
actual joint state; the target state integrates the command. Before the plant's first reading the arm is
reported at ``q0`` at rest. So the whole stack can run on the real protocol with the same physics.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from emulators.ur.joint_source import N_JOINTS, JointSample, JointSource
from htmpc_stack.messages import ArmJointState, ArmJointVelocityCommand
from htmpc_stack.node import Latest, Publisher


class PlantJointSource(JointSource):
    """``command``: publisher on ``plant/cmd/arm``; ``state``: subscription to ``plant/state/arm``; ``q0`` [rad]."""

    def __init__(self, command: Publisher[ArmJointVelocityCommand], state: Latest[ArmJointState],
                 q0: Sequence[float]) -> None:
        self._command = command
        self._state = state
        self._q0 = tuple(float(q) for q in q0)
        self._target_q: np.ndarray | None = None
        self._target_qd = np.zeros(N_JOINTS)

    def advance(self, dt_s: float, qd_command: np.ndarray) -> JointSample:
        command = np.asarray(qd_command, dtype=float)
        self._command.publish(qd=tuple(command.tolist()))
        if self._target_q is None:
            self._target_q = np.array(self.sample().actual_q)
        self._target_q = self._target_q + command * dt_s
        self._target_qd = command.copy()
        return self.sample()

    def sample(self) -> JointSample:
        state = self._state.get()
        q, qd = (state.q, state.qd) if state is not None else (self._q0, (0.0,) * N_JOINTS)
        target_q = tuple(self._target_q.tolist()) if self._target_q is not None else tuple(q)
        return JointSample(tuple(q), tuple(qd), target_q, tuple(self._target_qd.tolist()))
