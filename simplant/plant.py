"""The MuJoCo stand-in for the robot hardware: velocity commands in, measured state out.

A command is a velocity per DoF: world-frame base rates (xdot, ydot, yawdot) and UR10 joint rates. It
is held (zero-order hold) until the next command. ``step(n)`` advances the physics by n timesteps.

Two ways to run it:
- lockstep (deterministic, faster than real time): the caller alternates ``apply_velocity_command``,
  ``step(n)`` and ``state()``; simulated time advances only when ``step`` is called.
- real time (hardware in the loop): the same loop paced by ``RealTimePacer``, e.g. at 100 Hz
  ``plant.step(5); pacer.wait()`` with the default 2 ms timestep.
"""

import logging

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from mm_description.frames import world_rates_to_body_twist
from simplant.config import PlantConfig
from simplant.errors import PlantError
from simplant.model_builder import build_model
from simplant.pose import wxyz_to_xyzw, xyzw_to_wxyz
from simplant.robot import JOINT_NAMES, NUM_BASE_DOF, NUM_DOF, VELOCITY_BOUNDS
from simplant.robot_model import BASE_BODY, EE_SITE
from simplant.scene import CHAIR_NAMES, PERSON_NAMES
from simplant.state import PlantArmState, PlantState, frozen_copy

logger = logging.getLogger(__name__)

_DIVERGENCE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)


class Plant:
    """The 9-DoF mobile manipulator and its world, simulated by MuJoCo at ``config.timestep_s``."""

    def __init__(self, config: PlantConfig | None = None) -> None:
        self._config = config or PlantConfig()
        self._model = build_model(self._config)
        self._data = mujoco.MjData(self._model)
        self._servo_kp = self._model.actuator_gainprm[:, 0].copy()
        self._servo_kv = -self._model.actuator_biasprm[:, 2].copy()
        limited = self._model.actuator_forcelimited.astype(bool)
        self._servo_force_limit = np.where(limited, self._model.actuator_forcerange[:, 1], np.inf)
        self._ee_site = self._model.site(EE_SITE).id
        scene_bodies = CHAIR_NAMES + PERSON_NAMES if self._config.scene else ()
        self._tracked = {name: self._model.body(name).id for name in (BASE_BODY, *scene_bodies)}
        self._mocap = {
            name: int(self._model.body_mocapid[self._tracked[name]])
            for name in PERSON_NAMES
            if name in self._tracked
        }
        self._velocity_bounds = np.asarray(VELOCITY_BOUNDS)
        self._clipped_commands = 0
        self._clipping = False
        self._rng: np.random.Generator | None = None
        self._measured: PlantState | None = None
        self._kinematics_stale = False
        self._warning_counts: tuple[int, ...] = ()
        self.reset()

    @property
    def config(self) -> PlantConfig:
        """The configuration the plant was built from."""
        return self._config

    @property
    def time(self) -> float:
        """Simulation time since the last reset [s]."""
        return float(self._data.time)

    @property
    def clipped_command_count(self) -> int:
        """How many commands were clipped to the velocity bounds since construction."""
        return self._clipped_commands

    @property
    def mj_model(self) -> mujoco.MjModel:
        """The MuJoCo model, for viewers and diagnostics; do not modify it."""
        return self._model

    @property
    def mj_data(self) -> mujoco.MjData:
        """The MuJoCo data, for viewers and diagnostics; change the plant only through its methods."""
        return self._data

    def reset(self, q0: ArrayLike | None = None) -> None:
        """Restart at time 0 at rest in ``q0`` [m, m, rad, rad x 6] (default ``config.q0``), commands zero.

        People go back to their initial poses and the measurement noise is re-seeded. Each servo
        setpoint is offset by the gravity load so that q0 is an equilibrium: the arm does not sag.
        """
        q = self._checked_vector(self._config.q0 if q0 is None else q0, "q0")
        limited = self._model.jnt_limited.astype(bool)
        low, high = self._model.jnt_range[:, 0], self._model.jnt_range[:, 1]
        outside = limited & ((q < low) | (q > high))
        if np.any(outside):
            names = [name for name, out in zip(JOINT_NAMES, outside, strict=True) if out]
            raise PlantError(
                f"q0 is outside the joint range of {names}: ranges {self._model.jnt_range[outside]}"
            )
        mujoco.mj_resetData(self._model, self._data)
        self._data.qpos[:] = q
        mujoco.mj_forward(self._model, self._data)
        self._data.act[:] = q + self._data.qfrc_bias / self._servo_kp
        mujoco.mj_forward(self._model, self._data)
        self._warning_counts = self._divergence_warning_counts()
        self._clipping = False
        noise = self._config.noise
        self._rng = None if noise is None else np.random.default_rng(noise.seed)
        self._measured = None
        self._kinematics_stale = False

    def apply_velocity_command(self, qd_world: ArrayLike) -> None:
        """Command a velocity per DoF, held until the next command.

        qd_world: shape (9,), [xdot m/s, ydot m/s, yawdot rad/s (world frame), 6 joint rates rad/s].
        Raises PlantError for a wrong shape or NaN/Inf, keeping the previous command. Values beyond
        ``VELOCITY_BOUNDS`` are clipped (and logged).
        """
        command = self._checked_vector(qd_world, "velocity command")
        clipped = np.clip(command, -self._velocity_bounds, self._velocity_bounds)
        over = clipped != command
        if np.any(over):
            self._clipped_commands += 1
            log = logger.debug if self._clipping else logger.warning
            names = [name for name, o in zip(JOINT_NAMES, over, strict=True) if o]
            log("velocity command clipped to the bounds on %s: %s -> %s", names, command[over], clipped[over])
        self._clipping = bool(np.any(over))
        self._data.ctrl[:] = clipped

    def step(self, n: int = 1) -> None:
        """Advance the physics by ``n`` >= 1 timesteps (n * config.timestep_s seconds)."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise PlantError(f"step count must be an integer >= 1, got {n!r}")
        mujoco.mj_step(self._model, self._data, nstep=int(n))
        self._limit_setpoints()
        self._measured = None
        self._kinematics_stale = True
        counts = self._divergence_warning_counts()
        if counts != self._warning_counts:
            self._warning_counts = counts
            raise PlantError(
                f"the physics diverged near t = {self.time:.3f} s and MuJoCo reset it; call reset()"
            )

    def _limit_setpoints(self) -> None:
        """Anti-windup: a servo at its force limit keeps its setpoint where the force just reaches the limit.

        The servo force is kp (s - q) - kv qdot with the setpoint s integrating the commanded velocity. While a
        force-limited DoF cannot follow (the base held by an obstacle, or turning an arm whose inertia needs more
        than the drive's force), s would run on ahead, and on release the servo would drive the DoF well past
        the commanded velocity to catch up (a base held for 3 s at 0.5 m/s reached 4.2 m/s). A motor's velocity
        loop saturates instead; so s is kept within the band where the force is within its limit, which leaves
        every servo that is not saturated as it is.
        """
        data = self._data
        kp = self._servo_kp
        centre = data.qpos + self._servo_kv * data.qvel / kp
        slack = self._servo_force_limit / kp
        np.clip(data.act, centre - slack, centre + slack, out=data.act)

    def state(self) -> PlantState:
        """The measured state now, with ``config.noise`` if set (drawn once per ``step`` call)."""
        if self._measured is None:
            q, v = self._data.qpos.copy(), self._data.qvel.copy()
            noise = self._config.noise
            if noise is not None and self._rng is not None:
                q += self._rng.normal(0.0, noise.q_std)
                v += self._rng.normal(0.0, noise.v_std)
            self._measured = PlantState(t=self.time, q=frozen_copy(q), v=frozen_copy(v))
        return self._measured

    def arm_joint_state(self) -> PlantArmState:
        """The measured UR10 joint angles [rad] and rates [rad/s]."""
        state = self.state()
        return PlantArmState(t=state.t, q=state.q[NUM_BASE_DOF:], v=state.v[NUM_BASE_DOF:])

    def base_pose(self) -> NDArray[np.float64]:
        """The measured base pose (x m, y m, yaw rad) in the world, shape (3,)."""
        return self.state().q[:NUM_BASE_DOF].copy()

    def base_twist_body(self) -> NDArray[np.float64]:
        """The measured base twist in the base frame (vx m/s, vy m/s, wz rad/s): wheel odometry."""
        state = self.state()
        return world_rates_to_body_twist(state.v[:NUM_BASE_DOF], float(state.q[2]))

    def ee_position(self) -> NDArray[np.float64]:
        """The true EE point (``EE_OFFSET_M`` along tool0 z) in the world [m], shape (3,)."""
        self._update_kinematics()
        return np.array(self._data.site_xpos[self._ee_site], dtype=np.float64)

    def bodies(self) -> dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """True poses of the tracked bodies: the robot base, chairs and people (when the scene is on).

        Returns name -> (position [m] shape (3,), orientation quaternion (x, y, z, w) shape (4,)),
        both in the world frame; body frames of chairs and people sit on the ground.
        """
        self._update_kinematics()
        return {
            name: (self._data.xpos[i].copy(), wxyz_to_xyzw(self._data.xquat[i]))
            for name, i in self._tracked.items()
        }

    def set_mocap_pose(
        self, name: str, position: ArrayLike, quat_xyzw: ArrayLike = (0.0, 0.0, 0.0, 1.0)
    ) -> None:
        """Move a person (a mocap body) to ``position`` [m] with orientation ``quat_xyzw`` (normalised)."""
        if name not in self._mocap:
            raise PlantError(f"'{name}' is not a movable body; movable bodies: {sorted(self._mocap)}")
        pos = np.asarray(position, dtype=np.float64)
        quat = np.asarray(quat_xyzw, dtype=np.float64)
        norm = np.linalg.norm(quat) if quat.shape == (4,) else 0.0
        if pos.shape != (3,) or not np.all(np.isfinite(pos)) or not (np.isfinite(norm) and norm > 0.0):
            raise PlantError(
                f"mocap pose needs a finite position (3,) and a non-zero quaternion (4,), "
                f"got {position!r}, {quat_xyzw!r}"
            )
        self._data.mocap_pos[self._mocap[name]] = pos
        self._data.mocap_quat[self._mocap[name]] = xyzw_to_wxyz(quat / norm)
        self._kinematics_stale = True

    def _update_kinematics(self) -> None:
        """Recompute body and site poses for the current qpos (mj_step leaves them one step behind)."""
        if self._kinematics_stale:
            mujoco.mj_kinematics(self._model, self._data)
            self._kinematics_stale = False

    def _divergence_warning_counts(self) -> tuple[int, ...]:
        return tuple(int(self._data.warning[w].number) for w in _DIVERGENCE_WARNINGS)

    @staticmethod
    def _checked_vector(values: ArrayLike, name: str) -> NDArray[np.float64]:
        try:
            vec = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise PlantError(f"{name} must be {NUM_DOF} numbers ordered as {JOINT_NAMES}") from exc
        if vec.shape != (NUM_DOF,):
            raise PlantError(f"{name} must have shape ({NUM_DOF},) ordered as {JOINT_NAMES}, got {vec.shape}")
        if not np.all(np.isfinite(vec)):
            raise PlantError(f"{name} contains NaN or Inf: {vec}")
        return vec
