"""The routers' access control and payload filters, generated from the key registry (``keys.KEY_RULES``).

:func:`access_control` returns Zenoh's ``access_control`` block for a router: ``enabled``, ``default_permission:
deny``, one subject per role (its certificate's common name, ``cert_common_names``), and per role the rules its
keys allow. Zenoh checks each message a router receives from a session (``ingress``) and sends to one
(``egress``) against the rules of the sender's or receiver's subject; a rule allows a message whose key
expression one of its ``key_exprs`` includes (zenoh ``zenoh/src/net/routing/interceptor/authorization.rs`` at
98fc881, ``policy_decision_point``: ``nodes_including``). What each role gets, for every key family of
KEY_RULES:

- ``put`` ingress on the keys the role may put on (the controller alone on the command keys, the drivers, the
  plant and the bridge on their state keys, the operator on the plan commands, instructions and events, the
  planner on the window, its progress and announcements);
- ``declare_subscriber`` ingress and ``put`` egress on the keys it may receive (the recorder: all data);
- ``declare_subscriber`` egress on all data keys: a publisher learns that a subscriber exists (Zenoh's
  write-side filtering, and the CLI's wait for its listener), never what it receives;
- liveliness: ``liveliness_token`` ingress on ``@alive/**`` for the roles that run a process; the operator (the
  supervisor) ``declare_liveliness_subscriber`` and ``liveliness_query`` ingress, ``liveliness_token`` and
  ``reply`` egress, also on every robot's tokens (its probe for another stack on the router);
- the routers (CN ``router`` and ``router-<host>``): every message both ways on every key, so that router to
  router links forward whatever the rules let in at the edge.

Everything else is denied. With ``nodes`` (process name -> role, e.g. from a profile with :func:`role_of`),
``status/<node>`` and ``@alive/<node>`` are allowed to the node's own role only; without, to every role that
runs a node.

:func:`payload_filters` returns Zenoh's ``low_pass_filter`` block: each key's payload cap enforced by the
router before anything is forwarded (``low_pass.rs`` at 98fc881; ``size_limit`` counts the payload and the
attachment).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from htmpc_stack.keys import (
    CONTROLLER,
    DRIVER,
    KEY_RULES,
    MOCAP,
    NODE_ROLES,
    OPERATOR,
    PLANNER,
    PLANT,
    PREFIX,
    RECORDER,
    ROLES,
    ROUTER,
    KeyRule,
    Keys,
    check_name,
)
from htmpc_stack.security.certs import ROUTER_PREFIX, router_name
from stackbase.errors import ConfigError

ALL_MESSAGES = ("put", "delete", "declare_subscriber", "query", "reply", "declare_queryable", "liveliness_token",
                "liveliness_query", "declare_liveliness_subscriber")
"""Zenoh's ACL message kinds (``DEFAULT_CONFIG.json5`` at 98fc881, ``access_control.rules[].messages``)."""
ATTACHMENT_ALLOWANCE_BYTES = 256
"""What a filter's ``size_limit`` adds to a key's payload cap for the publisher id attachment [bytes]."""

MODULE_ROLES: Mapping[str, str] = {
    "drivers.ur10": DRIVER,
    "drivers.ridgeback": DRIVER,
    "htmpc.node": CONTROLLER,
    "planner.node": PLANNER,
    "recordings.recorder": RECORDER,
    "mocap_bridge": MOCAP,
    "simplant.node": PLANT,
    "htmpc_stack.router": ROUTER,
}
"""The role of each process module; a module under ``emulators.`` is the plant (the hardware's stand-in)."""


def role_of(process: Any) -> str:
    """The role (certificate CN) of a profile's process: its ``role`` if the profile sets one, else its module's
    (:data:`MODULE_ROLES`; ``emulators.*`` -> plant). Raises ConfigError for a module without one."""
    role = getattr(process, "role", None)
    if role is not None:
        if role not in ROLES:
            raise ConfigError(f"process {getattr(process, 'name', '?')!r}: role {role!r}; expected one of "
                              f"{', '.join(ROLES)}")
        return str(role)
    module = str(getattr(process, "module", ""))
    if module in MODULE_ROLES:
        return MODULE_ROLES[module]
    if module.startswith("emulators."):
        return PLANT
    raise ConfigError(f"process {getattr(process, 'name', '?')!r}: no role for module {module!r} (known: "
                      f"{', '.join(sorted(MODULE_ROLES))}, emulators.*); set its role: one of {', '.join(ROLES)}")


def access_control(robot: str, *, routers: Sequence[str] = (), nodes: Mapping[str, str] | None = None) -> dict:
    """Zenoh's ``access_control`` block for the routers of ``robot``'s bus (see the module docstring).

    ``routers``: the host names whose routers (CN ``router-<host>``) forward for each other; the CN ``router``
    is always one. ``nodes``: process name -> role, to give each node its own ``status`` and liveliness keys.
    """
    keys = Keys(robot)
    for name, role in (nodes or {}).items():
        check_name(name, "node")
        if role not in ROLES:
            raise ConfigError(f"node {name!r}: role {role!r}; expected one of {', '.join(ROLES)}")
    grants: dict[str, dict[tuple[str, str], list[str]]] = {role: {} for role in ROLES if role != ROUTER}

    def allow(role: str, message: str, flow: str, key_expr: str) -> None:
        if role == ROUTER:
            return  # the routers' own rule allows everything
        exprs = grants[role].setdefault((message, flow), [])
        if key_expr not in exprs:
            exprs.append(key_expr)

    everything = keys.everything
    for rule in KEY_RULES:
        if rule.liveliness:
            _liveliness(rule, keys, nodes, allow)
            continue
        for role, expr in _putters(rule, keys, nodes):
            allow(role, "put", "ingress", expr)
        for role in rule.subscribe:
            allow(role, "declare_subscriber", "ingress", rule.key_expr(robot))
            allow(role, "put", "egress", rule.key_expr(robot))
    allow(RECORDER, "declare_subscriber", "ingress", everything)  # it records <root>/**
    for role in grants:
        allow(role, "declare_subscriber", "egress", everything)
    every_robot_alive = f"{PREFIX}/*/@alive/**"
    for message, flow in (("liveliness_query", "ingress"), ("liveliness_token", "egress"), ("reply", "egress"),
                          ("declare_liveliness_subscriber", "ingress")):
        allow(OPERATOR, message, flow, every_robot_alive)

    rules: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    for role, granted in grants.items():
        ids = []
        for (message, flow), exprs in granted.items():
            rule_id = f"{role}-{message}-{flow}"
            rules.append({"id": rule_id, "messages": [message], "flows": [flow], "permission": "allow",
                          "key_exprs": exprs})
            ids.append(rule_id)
        subjects.append({"id": role, "cert_common_names": [role]})
        if ids:
            policies.append({"id": f"{role}-policy", "rules": ids, "subjects": [role]})
    router_cns = [ROUTER, *(router_name(host) for host in routers)]
    rules.append({"id": "router-forwards-everything", "messages": list(ALL_MESSAGES), "flows": ["ingress", "egress"],
                  "permission": "allow", "key_exprs": ["**", "@/**", f"{PREFIX}/**", f"{PREFIX}/*/@alive/**"]})
    subjects.append({"id": "routers", "cert_common_names": router_cns})
    policies.append({"id": "routers-policy", "rules": ["router-forwards-everything"], "subjects": ["routers"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def payload_filters(robot: str) -> list[dict[str, Any]]:
    """Zenoh's ``low_pass_filter`` block: every data key's payload cap (plus the attachment), ingress and egress,
    on the routers of ``robot``'s bus."""
    by_cap: dict[int, list[str]] = {}
    for rule in KEY_RULES:
        if not rule.liveliness:
            by_cap.setdefault(rule.max_payload_bytes, []).append(rule.key_expr(robot))
    return [{"id": f"cap-{cap}-bytes", "flows": ["ingress", "egress"], "messages": ["put", "reply"],
             "key_exprs": exprs, "size_limit": cap + ATTACHMENT_ALLOWANCE_BYTES}
            for cap, exprs in sorted(by_cap.items())]


def _putters(rule: KeyRule, keys: Keys, nodes: Mapping[str, str] | None) -> list[tuple[str, str]]:
    """(role, key expression) pairs that may put on ``rule``'s keys: per node for ``status/*`` given ``nodes``."""
    if rule.pattern == "status/*" and nodes is not None:
        return [(role, keys.status(name)) for name, role in nodes.items() if role in rule.put]
    return [(role, rule.key_expr(keys.robot)) for role in rule.put]


def _liveliness(rule: KeyRule, keys: Keys, nodes: Mapping[str, str] | None, allow: Any) -> None:
    if nodes is not None:
        for name, role in nodes.items():
            if role in rule.put:
                allow(role, "liveliness_token", "ingress", f"{keys.alive(name)}/**")
    else:
        for role in rule.put:
            allow(role, "liveliness_token", "ingress", rule.key_expr(keys.robot))
    for role in rule.subscribe:
        allow(role, "declare_liveliness_subscriber", "ingress", rule.key_expr(keys.robot))
        allow(role, "liveliness_token", "egress", rule.key_expr(keys.robot))


__all__ = ["ALL_MESSAGES", "MODULE_ROLES", "NODE_ROLES", "ROUTER_PREFIX", "access_control", "payload_filters",
           "role_of"]
