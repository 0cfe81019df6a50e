"""Every Zenoh key expression of the stack, versioned under ``htmpc/@v1/<robot>``.

No other module writes a key string by hand: build a :class:`Keys` for the robot and use its
attributes. Layout (``<root>`` = ``htmpc/@v1/<robot>``)::

    <root>/state/arm/joints          ArmJointState            drivers/ur10 -> htmpc
    <root>/state/base/odom           BaseOdometry             drivers/ridgeback -> htmpc
    <root>/state/base/pose           BasePose                 mocap_bridge -> htmpc, planner
    <root>/mocap/bodies/<name>       TrackedBody              mocap_bridge -> planner
    <root>/state/epoch/<source>      StateEpoch               simplant (on hardware: a driver, mocap) -> planner
    <root>/cmd/arm/joint_velocity    ArmJointVelocityCommand  htmpc -> drivers/ur10
    <root>/cmd/base/twist            BaseTwistCommand         htmpc -> drivers/ridgeback
    <root>/plan/tasks                TaskWindow               planner -> htmpc
    <root>/plan/progress             PlanProgress             planner -> everyone
    <root>/plan/instruction          Instruction              htmpc-stack say -> planner
    <root>/plan/announcement         PlanAnnouncement         planner -> htmpc-stack say, everyone
    <root>/plan/command              PlanCommand              htmpc-stack plan, say (Ctrl-C) -> planner
    <root>/plan/event                PlanEvent                htmpc-stack event (an operator, a sensor) -> planner
    <root>/ctrl/status               ControllerStatus         htmpc -> planner
    <root>/plant/step/request        PlantStepRequest         htmpc (lockstep) -> simplant
    <root>/plant/step/ack            PlantStepAck             simplant -> whoever steps it
    <root>/plant/state/arm           ArmJointState            simplant -> sim backend of drivers/ur10
    <root>/plant/state/base          PlantBaseState           simplant -> sim backends of ridgeback, mocap_bridge
    <root>/plant/bodies/<name>       TrackedBody              simplant -> sim backend of mocap_bridge
    <root>/plant/cmd/arm             ArmJointVelocityCommand  sim backend of drivers/ur10 -> simplant
    <root>/plant/cmd/base            BaseTwistCommand         sim backend of drivers/ridgeback -> simplant
    <root>/emulator/<name>/control   EmulatorControl          htmpc-stack inject, tests -> a hardware emulator
    <root>/status/<node>             NodeStatus               every node, ~1 Hz
    <root>/@alive/<node>[/<run>]     liveliness token         every node, while it runs

The ``plant/state``, ``plant/bodies`` and ``plant/cmd`` keys are the simulated plant's raw truth and
actuator inputs: only the ``sim`` backends of the drivers and the motion-capture bridge use them; the rest
of the stack sees the same keys in simulation and on hardware.

``@v1`` and ``@alive`` are Zenoh *verbatim* chunks: wildcards never match them, so ``htmpc/**``
cannot reach into a future ``@v2`` layout and ``<root>/**`` (all data) never matches the
liveliness tokens, which have their own wildcard :attr:`Keys.all_alive`.

Run ids: a process started by the supervisor gets the supervisor's run id in the environment
(:data:`RUN_ID_ENV`) and declares its token as ``<root>/@alive/<node>/<run>``
(:meth:`Keys.own_alive`), so a supervisor gates its start-up on the tokens of its own processes only
(:meth:`Keys.run_alive`), never on those of another stack that shares the bus.

Who may use each key, and how large its payloads may be: :data:`KEY_RULES`, one :class:`KeyRule` per key
family, with the roles (:data:`ROLES`, one certificate each) that may put on it and that may subscribe to it,
and its payload cap. The routers' access control (:func:`htmpc_stack.security.acl.access_control`) is
generated from it, every subscription drops a payload above its key's cap before decoding it
(:func:`payload_cap`), and a test fails when a key of :class:`Keys` has no rule.
"""

from __future__ import annotations

import os
import re
import secrets
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import Any, Self, overload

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


ANY_STACK_ALIVE = f"{PREFIX}/*/@alive/**"
"""Every liveliness token of any robot and run: who answers on a router."""

RUN_ID_ENV = "HTMPC_RUN_ID"
"""Environment variable in which the supervisor passes its run id to the processes it starts."""


def new_run_id() -> str:
    """A fresh run id: ``r`` and 12 hex digits, a valid key chunk."""
    return f"r{secrets.token_hex(6)}"


def run_id_from_environment() -> str | None:
    """The run id this process was started with (:data:`RUN_ID_ENV`), or None outside a supervised run.

    Raises ``ValueError`` if the variable is set to something that is not a valid name.
    """
    value = os.environ.get(RUN_ID_ENV)
    return None if not value else check_name(value, "run id")


class _Key(property):
    """A key of the layout under the robot's root: ``Keys("mm1").<name>`` is ``htmpc/@v1/mm1/<path>``."""

    def __init__(self, path: str, doc: str | None = None) -> None:
        super().__init__(lambda keys: f"{keys.root}/{path}", doc=doc)
        self.__doc__ = doc  # a subclass of property keeps its class's docstring otherwise
        self.path = path

    @overload
    def __get__(self, instance: None, owner: type | None = None, /) -> Self: ...
    @overload
    def __get__(self, instance: object, owner: type | None = None, /) -> str: ...
    def __get__(self, instance: object, owner: type | None = None, /) -> Any:
        return super().__get__(instance, owner)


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
    state_arm_joints = _Key("state/arm/joints")
    state_base_odom = _Key("state/base/odom", "Wheel odometry twist of the base.")
    state_base_pose = _Key("state/base/pose", "Motion-capture pose of the base in the world frame.")

    def state_epoch(self, source: str) -> str:
        """The epoch a source of state announces (a restart or discontinuity starts a new one)."""
        return f"{self.root}/state/epoch/{check_name(source, 'source')}"

    all_state_epochs = _Key("state/epoch/*")

    def mocap_body(self, name: str) -> str:
        """A tracked body (person, object) by its motion-capture name."""
        return f"{self.root}/mocap/bodies/{check_name(name, 'body')}"

    # Commands, consumed by the drivers.
    cmd_arm_joint_velocity = _Key("cmd/arm/joint_velocity")
    cmd_base_twist = _Key("cmd/base/twist")

    # Planning and control.
    plan_tasks = _Key("plan/tasks", "The task window the controller executes.")
    plan_progress = _Key("plan/progress")
    plan_instruction = _Key("plan/instruction",
                            "An instruction in words for the planner to plan and run (``htmpc-stack say``).")
    plan_announcement = _Key("plan/announcement",
                             "The planner's answer to an instruction: the plan it accepted, or why it refused.")
    plan_command = _Key("plan/command", "Pause, resume or abort the running plan.")
    plan_event = _Key("plan/event", "A named event (\"ball taken\") that ends an EE task held until it.")
    ctrl_status = _Key("ctrl/status")

    # Lockstep simulation: a request to advance the plant, acknowledged once it has stepped.
    plant_step_request = _Key("plant/step/request")
    plant_step_ack = _Key("plant/step/ack")

    # Simulated plant: raw truth and actuator inputs, used only by the sim backends.
    plant_state_arm = _Key("plant/state/arm", "True UR10 joint state of the simulated plant.")
    plant_state_base = _Key("plant/state/base",
                            "True base pose (world frame) and twist (base frame) of the simulated plant.")

    def plant_body(self, name: str) -> str:
        """True pose of a body of the simulated world (person, object) by its name."""
        return f"{self.root}/plant/bodies/{check_name(name, 'body')}"

    plant_cmd_arm = _Key("plant/cmd/arm", "Joint velocities the simulated UR10 executes.")
    plant_cmd_base = _Key("plant/cmd/base", "Base-frame twist the simulated Ridgeback executes.")

    def emulator_control(self, name: str) -> str:
        """Fault injection into the hardware emulator process ``name`` (a command in words)."""
        return f"{self.root}/emulator/{check_name(name, 'emulator')}/control"

    # Node graph.
    def status(self, node: str) -> str:
        """Periodic ``NodeStatus`` of ``node``."""
        return f"{self.root}/status/{check_name(node, 'node')}"

    def alive(self, node: str, run: str | None = None) -> str:
        """Liveliness token of ``node``: present exactly while the node runs.

        With ``run`` (the supervisor's run id) the key gets it as a last chunk: ``@alive/<node>/<run>``.
        """
        key = f"{self.root}/@alive/{check_name(node, 'node')}"
        return key if run is None else f"{key}/{check_name(run, 'run id')}"

    def own_alive(self, node: str) -> str:
        """The key this process declares its liveliness token on: :meth:`alive` with the run id it was
        started with (:func:`run_id_from_environment`), if any."""
        return self.alive(node, run_id_from_environment())

    def run_alive(self, run: str) -> str:
        """Liveliness wildcard of the processes of one run (``@alive/*/<run>``)."""
        return f"{self.root}/@alive/*/{check_name(run, 'run id')}"

    def node_of_run(self, key: str, run: str) -> str:
        """The node whose token ``key`` is, for a key matching :meth:`run_alive` ``(run)``.

        Raises ``ValueError`` otherwise.
        """
        head = f"{self.root}/@alive/"
        tail = f"/{run}"
        if not (key.startswith(head) and key.endswith(tail)):
            raise ValueError(f"key {key!r} does not match {self.run_alive(run)!r}")
        return check_name(key[len(head):-len(tail)], "node")

    # Wildcards.
    everything = _Key("**", "All data of the robot (not the liveliness tokens): what the recorder subscribes to.")
    all_bodies = _Key("mocap/bodies/*")
    all_plant_bodies = _Key("plant/bodies/*")
    all_status = _Key("status/*")
    all_alive = _Key("@alive/*", """Liveliness wildcard of the tokens without a run id: use with
        ``session.liveliness().declare_subscriber``.""")

    def name_in(self, key: str, wildcard: str) -> str:
        """The name that ``key`` has in place of the final ``*`` of ``wildcard``.

        E.g. ``keys.name_in(str(sample.key_expr), keys.all_alive)`` is the node whose token changed.
        Raises ``ValueError`` unless ``key`` is ``wildcard`` with one valid name for its ``*``.
        """
        head, _, star = wildcard.rpartition("/")
        if star != "*" or not key.startswith(f"{head}/"):
            raise ValueError(f"key {key!r} does not match {wildcard!r}")
        return check_name(key.removeprefix(f"{head}/"), "key chunk")


# --- who may use each key, and its payload cap ---------------------------------------------------------------
DRIVER, CONTROLLER, PLANNER, OPERATOR, RECORDER, MOCAP, PLANT, ROUTER = ROLES = (
    "driver", "controller", "planner", "operator", "recorder", "mocap", "plant", "router")
"""The roles of the bus, one certificate each (CN = the role): ``driver`` the UR10 and Ridgeback drivers,
``controller`` htmpc, ``planner``, ``operator`` the command-line tools (the supervisor of ``up``/``demo``,
``plan``, ``say``, ``event``, ``inject``, ``bench``), ``recorder``, ``mocap`` the motion-capture bridge,
``plant`` simplant and the hardware emulators, ``router`` the Zenoh routers."""
HOST_NAME = re.compile(r"[a-z][a-z0-9-]{0,62}")
"""A machine's name in a profile's ``hosts:``: it goes into its router's certificate name, ``router-<host>``."""


def router_role(host: str | None) -> str:
    """The certificate name and common name of a machine's router, ``router-<host>``, or ``router`` (the one
    machine's); raises ValueError for a host name that cannot be one (:data:`HOST_NAME`)."""
    if host is None:
        return ROUTER
    if not isinstance(host, str) or HOST_NAME.fullmatch(host) is None:
        raise ValueError(f"host name {host!r}: expected 1-63 lowercase letters, digits or '-', starting with a letter")
    return f"{ROUTER}-{host}"


NODE_ROLES = (DRIVER, CONTROLLER, PLANNER, RECORDER, MOCAP, PLANT)
"""The roles whose processes are nodes (:class:`~htmpc_stack.node.Node`): each publishes its NodeStatus and holds a
liveliness token."""

SMALL_PAYLOAD_BYTES = 4 * 1024
"""Cap of the state, command, status and plant messages [bytes]: each is a few hundred bytes (the largest, a
NodeStatus with a 500-character detail, under 2.5 KiB)."""
TEXT_PAYLOAD_BYTES = 64 * 1024
"""Cap of the messages with free text of no fixed length (PlanProgress.stopped, ControllerStatus.last_fallback,
an instruction) [bytes]."""
ANNOUNCEMENT_PAYLOAD_BYTES = 2**20
"""Cap of a PlanAnnouncement (up to 2 x 200 lines of 400 characters) [bytes]."""
WINDOW_PAYLOAD_BYTES = 2 * 2**20
"""Cap of a task window [bytes]: a delivery window is under 1 KiB; this admits about 20 000 sampled 3-D
reference points in all (the controller samples its window at 10 Hz)."""


@dataclass(frozen=True)
class KeyRule:
    """Who may use one key family, relative to the robot's root.

    ``pattern``: the key's chunks, ``*`` standing for one name chunk (``status/*``) and a final ``**`` for any
    chunks after it (the liveliness tokens ``@alive/**``). ``put``: the roles that may publish on it (for a
    liveliness rule: declare a token). ``subscribe``: the roles that may receive it. ``max_payload_bytes``: the
    largest payload a subscriber decodes [bytes] (0: no payload, a liveliness token). ``what``: for people.
    ``single_source``: one publisher feeds the key, so a second id beside it (or one id's ``seq`` going back) is
    evidence of an intruder, on which its readers hold; False for the operator's keys, where any number of
    ``htmpc-stack`` invocations, each with its own id, may publish at once.
    """

    pattern: str
    put: tuple[str, ...]
    subscribe: tuple[str, ...]
    max_payload_bytes: int
    what: str
    liveliness: bool = False
    single_source: bool = True

    def __post_init__(self) -> None:
        for role in (*self.put, *self.subscribe):
            if role not in ROLES:
                raise ValueError(f"key rule {self.pattern!r}: unknown role {role!r}; known: {', '.join(ROLES)}")

    def key_expr(self, robot: str) -> str:
        """The Zenoh key expression of the family for ``robot``."""
        return f"{Keys(robot).root}/{self.pattern}"

    def matches(self, relative: str) -> bool:
        """Whether a concrete key (relative to the root, no wildcards) belongs to this family."""
        return _pattern(self.pattern).fullmatch(relative) is not None


def _readers(*roles: str) -> tuple[str, ...]:
    """``roles`` and the recorder, which receives every data key."""
    return (*roles, RECORDER)


KEY_RULES: tuple[KeyRule, ...] = (
    KeyRule("state/arm/joints", (DRIVER,), _readers(CONTROLLER, PLANNER, OPERATOR), SMALL_PAYLOAD_BYTES,
            "ArmJointState, the UR10 driver's readings"),
    KeyRule("state/base/odom", (DRIVER,), _readers(CONTROLLER, PLANNER, OPERATOR), SMALL_PAYLOAD_BYTES,
            "BaseOdometry, the Ridgeback driver's readings"),
    KeyRule("state/base/pose", (MOCAP,), _readers(CONTROLLER, PLANNER, OPERATOR), SMALL_PAYLOAD_BYTES,
            "BasePose, the motion-capture bridge's"),
    KeyRule("state/epoch/*", (PLANT, DRIVER, MOCAP), _readers(PLANNER, OPERATOR), SMALL_PAYLOAD_BYTES,
            "StateEpoch of each source of state"),
    KeyRule("mocap/bodies/*", (MOCAP,), _readers(PLANNER, OPERATOR), SMALL_PAYLOAD_BYTES,
            "TrackedBody, the bridge's tracked bodies"),
    KeyRule("cmd/arm/joint_velocity", (CONTROLLER,), _readers(DRIVER, OPERATOR), SMALL_PAYLOAD_BYTES,
            "ArmJointVelocityCommand, the controller's"),
    KeyRule("cmd/base/twist", (CONTROLLER,), _readers(DRIVER, OPERATOR), SMALL_PAYLOAD_BYTES,
            "BaseTwistCommand, the controller's"),
    KeyRule("plan/tasks", (PLANNER,), _readers(CONTROLLER, OPERATOR), WINDOW_PAYLOAD_BYTES,
            "TaskWindow, the planner's"),
    KeyRule("plan/progress", (PLANNER,), _readers(OPERATOR), TEXT_PAYLOAD_BYTES, "PlanProgress, the planner's"),
    KeyRule("plan/instruction", (OPERATOR,), _readers(PLANNER), TEXT_PAYLOAD_BYTES,
            "Instruction (htmpc-stack say)", single_source=False),
    KeyRule("plan/announcement", (PLANNER,), _readers(OPERATOR), ANNOUNCEMENT_PAYLOAD_BYTES,
            "PlanAnnouncement, the planner's answer"),
    KeyRule("plan/command", (OPERATOR,), _readers(PLANNER, DRIVER, CONTROLLER), SMALL_PAYLOAD_BYTES,
            "PlanCommand (htmpc-stack plan): pause, resume (also the drivers' and the controller's hold), abort",
            single_source=False),
    KeyRule("plan/event", (OPERATOR,), _readers(PLANNER), SMALL_PAYLOAD_BYTES, "PlanEvent (htmpc-stack event)",
            single_source=False),
    KeyRule("ctrl/status", (CONTROLLER,), _readers(PLANNER, OPERATOR), TEXT_PAYLOAD_BYTES,
            "ControllerStatus, the controller's"),
    KeyRule("plant/step/request", (CONTROLLER,), _readers(PLANT), SMALL_PAYLOAD_BYTES,
            "PlantStepRequest (lockstep), the controller's"),
    KeyRule("plant/step/ack", (PLANT,), _readers(CONTROLLER, OPERATOR), SMALL_PAYLOAD_BYTES,
            "PlantStepAck (lockstep), simplant's"),
    KeyRule("plant/state/arm", (PLANT,), _readers(DRIVER, PLANT), SMALL_PAYLOAD_BYTES,
            "the simulated UR10's truth: simplant -> the sim backend, the UR emulator"),
    KeyRule("plant/state/base", (PLANT,), _readers(DRIVER, MOCAP, PLANT), SMALL_PAYLOAD_BYTES,
            "the simulated base's truth: simplant -> the sim backends, the emulators"),
    KeyRule("plant/bodies/*", (PLANT,), _readers(MOCAP, PLANT), SMALL_PAYLOAD_BYTES,
            "the simulated bodies: simplant -> the sim mocap backend, the mocap emulator"),
    KeyRule("plant/cmd/arm", (DRIVER, PLANT), _readers(PLANT), SMALL_PAYLOAD_BYTES,
            "what the simulated UR10 executes: the sim backend or the UR emulator -> simplant"),
    KeyRule("plant/cmd/base", (DRIVER, PLANT), _readers(PLANT), SMALL_PAYLOAD_BYTES,
            "what the simulated base executes: the sim backend or the Ridgeback emulator -> simplant"),
    KeyRule("emulator/*/control", (OPERATOR,), _readers(PLANT), SMALL_PAYLOAD_BYTES,
            "EmulatorControl (htmpc-stack inject)", single_source=False),
    KeyRule("status/*", NODE_ROLES, _readers(CONTROLLER, OPERATOR), SMALL_PAYLOAD_BYTES,
            "NodeStatus of every node (the controller follows the drivers')"),
    KeyRule("@alive/**", (*NODE_ROLES, ROUTER), (OPERATOR,), 0,
            "liveliness tokens of every process (the supervisor gates and watches them)", liveliness=True),
)
"""Every key family of the stack (see :class:`KeyRule`); ``tests/test_bus_keys.py`` fails when a key of
:class:`Keys` has none."""

ZENOH_MAX_MESSAGE_BYTES = max(rule.max_payload_bytes for rule in KEY_RULES) + 2**20
"""The figure for Zenoh's own receive limit, ``transport/link/rx/max_message_size`` [bytes]: the largest cap
and 1 MiB for the key, the attachment and the headers. Zenoh drops a fragmented message beyond it without
closing the link; it applies only with shared memory off (``transport/shared_memory/enabled: false``: on one
host Zenoh otherwise moves large payloads through shared memory, unfragmented)."""


def rule_for(key: str) -> KeyRule | None:
    """The rule of a concrete key of any robot (``htmpc/@v1/<robot>/...``), or None for a key outside the
    layout."""
    return _rule_for(key)


def payload_cap(key: str) -> int:
    """The largest payload a subscriber decodes on ``key`` [bytes]; the decoder's own bound for a key outside the
    layout."""
    rule = _rule_for(key)
    return MAX_DECODED_BYTES if rule is None or rule.liveliness else rule.max_payload_bytes


def single_source(key: str) -> bool:
    """Whether one publisher feeds ``key`` (see :attr:`KeyRule.single_source`); True for a key outside the
    layout."""
    rule = _rule_for(key)
    return rule is None or rule.single_source


MAX_DECODED_BYTES = 8 * 2**20
"""What :func:`htmpc_stack.messages.decode` accepts at most [bytes]: the cap of a key outside the layout."""


@lru_cache(maxsize=4096)
def _rule_for(key: str) -> KeyRule | None:
    head = f"{PREFIX}/"
    if not key.startswith(head):
        return None
    _robot, sep, relative = key[len(head):].partition("/")
    if not sep:
        return None
    return next((rule for rule in KEY_RULES if rule.matches(relative)), None)


@cache
def _pattern(pattern: str) -> re.Pattern[str]:
    chunks = [r"[^/]+" if chunk == "*" else r".+" if chunk == "**" else re.escape(chunk)
              for chunk in pattern.split("/")]
    return re.compile("/".join(chunks))
