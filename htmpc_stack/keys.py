"""Every Zenoh key expression of the stack, versioned under ``htmpc/@v1/<robot>``.

No other module writes a key string by hand: build a :class:`Keys` for the robot and use its
attributes. Layout (``<root>`` = ``htmpc/@v1/<robot>``)::

    <root>/state/arm/joints          ArmJointState            drivers/ur10 -> htmpc
    <root>/state/base/odom           BaseOdometry             drivers/ridgeback -> htmpc
    <root>/state/base/pose           BasePose                 mocap_bridge -> htmpc, planner
    <root>/mocap/bodies/<name>       TrackedBody              mocap_bridge -> planner
    <root>/cmd/arm/joint_velocity    ArmJointVelocityCommand  htmpc -> drivers/ur10
    <root>/cmd/base/twist            BaseTwistCommand         htmpc -> drivers/ridgeback
    <root>/plan/tasks                TaskWindow               planner -> htmpc
    <root>/plan/progress             PlanProgress             planner -> everyone
    <root>/ctrl/status               ControllerStatus         htmpc -> planner
    <root>/plant/step/request        PlantStepRequest         htmpc (lockstep) -> simplant
    <root>/plant/step/ack            PlantStepAck             simplant -> whoever steps it
    <root>/plant/state/arm           ArmJointState            simplant -> sim backend of drivers/ur10
    <root>/plant/state/base          PlantBaseState           simplant -> sim backends of ridgeback, mocap_bridge
    <root>/plant/bodies/<name>       TrackedBody              simplant -> sim backend of mocap_bridge
    <root>/plant/cmd/arm             ArmJointVelocityCommand  sim backend of drivers/ur10 -> simplant
    <root>/plant/cmd/base            BaseTwistCommand         sim backend of drivers/ridgeback -> simplant
    <root>/status/<node>             NodeStatus               every node, ~1 Hz
    <root>/@alive/<node>             liveliness token         every node, while it runs

The ``plant/state``, ``plant/bodies`` and ``plant/cmd`` keys are the simulated plant's raw truth and
actuator inputs: only the ``sim`` backends of the drivers and the motion-capture bridge use them; the rest
of the stack sees the same keys in simulation and on hardware.

``@v1`` and ``@alive`` are Zenoh *verbatim* chunks: wildcards never match them, so ``htmpc/**``
cannot reach into a future ``@v2`` layout and ``<root>/**`` (all data) never matches the
liveliness tokens, which have their own wildcard :attr:`Keys.all_alive`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

PREFIX = "htmpc/@v1"
"""Protocol root; bump the version chunk on any incompatible key or message change."""

NAME_RULE = "1-64 characters: a lowercase letter, then lowercase letters, digits, '_' or '-'"
NAME_PATTERN = re.compile(r"[a-z][a-z0-9_-]{0,63}")
"""Names that become one key chunk (robot, node, tracked body) or identify a task."""


def check_name(name: object, what: str) -> str:
    """Return ``name`` if it is a valid single-chunk name, else raise ``ValueError`` citing the rule."""
    if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) is None:
        raise ValueError(f"invalid {what} name {name!r}: expected {NAME_RULE}")
    return name


@dataclass(frozen=True)
class Keys:
    """Key expressions of one robot, e.g. ``Keys("mm1").cmd_base_twist``."""

    robot: str = "mm1"

    def __post_init__(self) -> None:
        check_name(self.robot, "robot")

    @property
    def root(self) -> str:
        """``htmpc/@v1/<robot>``: the robot's key space."""
        return f"{PREFIX}/{self.robot}"

    # State, measured by the drivers and the motion-capture bridge.
    @property
    def state_arm_joints(self) -> str:
        return f"{self.root}/state/arm/joints"

    @property
    def state_base_odom(self) -> str:
        """Wheel odometry twist of the base."""
        return f"{self.root}/state/base/odom"

    @property
    def state_base_pose(self) -> str:
        """Motion-capture pose of the base in the world frame."""
        return f"{self.root}/state/base/pose"

    def mocap_body(self, name: str) -> str:
        """A tracked body (person, object) by its motion-capture name."""
        return f"{self.root}/mocap/bodies/{check_name(name, 'body')}"

    # Commands, consumed by the drivers.
    @property
    def cmd_arm_joint_velocity(self) -> str:
        return f"{self.root}/cmd/arm/joint_velocity"

    @property
    def cmd_base_twist(self) -> str:
        return f"{self.root}/cmd/base/twist"

    # Planning and control.
    @property
    def plan_tasks(self) -> str:
        """The task window the controller executes."""
        return f"{self.root}/plan/tasks"

    @property
    def plan_progress(self) -> str:
        return f"{self.root}/plan/progress"

    @property
    def ctrl_status(self) -> str:
        return f"{self.root}/ctrl/status"

    # Lockstep simulation: a request to advance the plant, acknowledged once it has stepped.
    @property
    def plant_step_request(self) -> str:
        return f"{self.root}/plant/step/request"

    @property
    def plant_step_ack(self) -> str:
        return f"{self.root}/plant/step/ack"

    # Simulated plant: raw truth and actuator inputs, used only by the sim backends.
    @property
    def plant_state_arm(self) -> str:
        """True UR10 joint state of the simulated plant."""
        return f"{self.root}/plant/state/arm"

    @property
    def plant_state_base(self) -> str:
        """True base pose (world frame) and twist (base frame) of the simulated plant."""
        return f"{self.root}/plant/state/base"

    def plant_body(self, name: str) -> str:
        """True pose of a body of the simulated world (person, object) by its name."""
        return f"{self.root}/plant/bodies/{check_name(name, 'body')}"

    @property
    def plant_cmd_arm(self) -> str:
        """Joint velocities the simulated UR10 executes."""
        return f"{self.root}/plant/cmd/arm"

    @property
    def plant_cmd_base(self) -> str:
        """Base-frame twist the simulated Ridgeback executes."""
        return f"{self.root}/plant/cmd/base"

    # Node graph.
    def status(self, node: str) -> str:
        """Periodic ``NodeStatus`` of ``node``."""
        return f"{self.root}/status/{check_name(node, 'node')}"

    def alive(self, node: str) -> str:
        """Liveliness token of ``node``: present exactly while the node runs."""
        return f"{self.root}/@alive/{check_name(node, 'node')}"

    # Wildcards.
    @property
    def everything(self) -> str:
        """All data of the robot (not the liveliness tokens): what the recorder subscribes to."""
        return f"{self.root}/**"

    @property
    def all_bodies(self) -> str:
        return f"{self.root}/mocap/bodies/*"

    @property
    def all_plant_bodies(self) -> str:
        return f"{self.root}/plant/bodies/*"

    @property
    def all_status(self) -> str:
        return f"{self.root}/status/*"

    @property
    def all_alive(self) -> str:
        """Liveliness wildcard: use with ``session.liveliness().declare_subscriber``."""
        return f"{self.root}/@alive/*"

    def name_in(self, key: str, wildcard: str) -> str:
        """The name that ``key`` has in place of the final ``*`` of ``wildcard``.

        E.g. ``keys.name_in(str(sample.key_expr), keys.all_alive)`` is the node whose token changed.
        Raises ``ValueError`` unless ``key`` is ``wildcard`` with one valid name for its ``*``.
        """
        head, _, star = wildcard.rpartition("/")
        if star != "*" or not key.startswith(f"{head}/"):
            raise ValueError(f"key {key!r} does not match {wildcard!r}")
        return check_name(key.removeprefix(f"{head}/"), "key chunk")
