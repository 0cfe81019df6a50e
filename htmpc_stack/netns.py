"""Network namespaces that stand in for machines: the multi-host tests and ``htmpc-stack bench --hosts``.

A :class:`Lab` makes one namespace per host (``robot``, ``compute``, ``operator`` by default), each with its own
loopback and one interface ``eth0``, and a fourth namespace holding a bridge (the lab's switch) that every host's
veth pair plugs into. Addresses are in :data:`SUBNET` and exist inside the namespaces only (the machine's own
namespace gets no interface, address or route), so every lab is isolated from the machine and from any other lab
(two labs may run at once with the same addresses). IPv6 is off in every namespace (no router solicitations, no
multicast listener reports): the only traffic is what the stack's processes send to each other's addresses.

Processes run in a host with :meth:`Lab.popen` (``ip netns exec NAME ...``); :meth:`Lab.cut` and :meth:`Lab.restore`
take a host's cable out of the switch and put it back (``ip link set ... down/up`` on the bridge's side: the host
sees its carrier go, as with a pulled cable). :meth:`Lab.close` kills whatever still runs in the namespaces (only
processes the lab started live there) and deletes them; it runs at exit too, and a lab whose creating process has
died is removed by the next one (names carry the creator's PID).

Needs root and ``ip`` (iproute2) with ``netns``; :func:`unavailable` says why not, for a clear skip.
"""

from __future__ import annotations

import atexit
import contextlib
import ipaddress
import logging
import os
import re
import secrets
import shutil
import signal
import subprocess
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from stackbase.errors import StackError

log = logging.getLogger(__name__)

SUBNET = ipaddress.IPv4Network("10.21.0.0/24")
"""The lab's addresses: host i (0-based, in the order given) is ``10.21.0.<i + 1>``."""
PREFIX = "htmpc"
"""Namespace names: ``htmpc-<creator pid>-<token>-<host>`` (the switch: ``...-lan``)."""
NETNS_DIR = Path("/run/netns")
HOSTS = ("robot", "compute", "operator")
_NAME = re.compile(rf"{PREFIX}-(?P<pid>[0-9]+)-[0-9a-f]+-[a-z][a-z0-9]*")


class LabError(StackError, RuntimeError):
    """A namespace, link or address could not be made; the message quotes the command and its output."""


def unavailable() -> str | None:
    """Why network namespaces cannot be made here (not root, no ``ip``, no netns support), or None."""
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    if shutil.which("ip") is None:
        return "the ip command (iproute2) is missing"
    probe = f"{PREFIX}-{os.getpid()}-{secrets.token_hex(3)}-probe"
    try:
        _ip("netns", "add", probe)
    except LabError as exc:
        return f"ip netns does not work here: {exc}"
    _ip("netns", "del", probe, check=False)
    return None


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    command = ["ip", *args]
    result = subprocess.run(command, capture_output=True, text=True, timeout=30, check=False)
    if check and result.returncode != 0:
        raise LabError(f"{' '.join(command)}: {result.stderr.strip() or f'exit status {result.returncode}'}")
    return result


def remove_stale() -> list[str]:
    """Delete the namespaces of labs whose creating process no longer runs (a test killed mid-way); their
    names."""
    removed = []
    for path in sorted(NETNS_DIR.glob(f"{PREFIX}-*")) if NETNS_DIR.is_dir() else []:
        match = _NAME.fullmatch(path.name)
        if match is None or _alive(int(match["pid"])):
            continue
        _kill_in(path.name)
        _ip("netns", "del", path.name, check=False)
        removed.append(path.name)
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _kill_in(namespace: str) -> None:
    """SIGKILL every process in ``namespace`` (a lab's: only what the lab started runs there)."""
    result = _ip("netns", "pids", namespace, check=False)
    for word in result.stdout.split():
        with contextlib.suppress(ValueError, ProcessLookupError, PermissionError):
            os.kill(int(word), signal.SIGKILL)


class Lab:
    """Hosts as network namespaces on one switch (see the module docstring); a context manager."""

    def __init__(self, hosts: Sequence[str] = HOSTS) -> None:
        if not hosts or len(set(hosts)) != len(hosts) or len(hosts) > 200:
            raise ValueError(f"hosts {hosts!r}: expected 1-200 distinct names")
        for host in hosts:
            if re.fullmatch(r"[a-z][a-z0-9]{0,11}", host) is None:  # its veth v-<host> fits 15 characters
                raise ValueError(f"host {host!r}: expected a lowercase letter, then up to 11 letters or digits")
        self.hosts = tuple(hosts)
        token = f"{PREFIX}-{os.getpid()}-{secrets.token_hex(3)}"
        self.namespaces = {host: f"{token}-{host}" for host in self.hosts}
        self.switch = f"{token}-lan"
        self._made: list[str] = []
        self._closed = False

    # ----------------------------------------------------------------------------------------------
    def address(self, host: str) -> str:
        """``host``'s address on the lab's network (:data:`SUBNET`)."""
        return str(SUBNET.network_address + self.hosts.index(host) + 1)

    def command(self, host: str, argv: Sequence[str]) -> list[str]:
        """``argv`` run inside ``host``'s namespace."""
        return ["ip", "netns", "exec", self.namespaces[host], *argv]

    def popen(self, host: str, argv: Sequence[str], **kwargs: Any) -> subprocess.Popen[Any]:
        """Start ``argv`` in ``host`` (``ip netns exec`` execs it: the PID is the program's)."""
        return subprocess.Popen(self.command(host, argv), **kwargs)

    def run(self, host: str, argv: Sequence[str], **kwargs: Any) -> subprocess.CompletedProcess[Any]:
        """Run ``argv`` in ``host`` to completion."""
        kwargs.setdefault("timeout", 120)
        kwargs.setdefault("check", False)
        return subprocess.run(self.command(host, argv), **kwargs)

    def cut(self, host: str) -> None:
        """Take ``host``'s cable out of the switch: its link goes down, nothing reaches it or leaves it."""
        _ip("-n", self.switch, "link", "set", f"v-{host}", "down")
        log.info("lab: %s cut off", host)

    def restore(self, host: str) -> None:
        """Plug ``host``'s cable back in."""
        _ip("-n", self.switch, "link", "set", f"v-{host}", "up")
        log.info("lab: %s reconnected", host)

    # ----------------------------------------------------------------------------------------------
    def start(self) -> Lab:
        """Make the namespaces, the switch and the links (LabError, with nothing left behind, if one fails)."""
        remove_stale()
        atexit.register(self.close)
        try:
            for namespace in (self.switch, *self.namespaces.values()):
                _ip("netns", "add", namespace)
                self._made.append(namespace)
                self._sysctl(namespace, "net.ipv6.conf.all.disable_ipv6=1", "net.ipv6.conf.default.disable_ipv6=1")
                _ip("-n", namespace, "link", "set", "lo", "up")
            _ip("-n", self.switch, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
            _ip("-n", self.switch, "link", "set", "br0", "up")
            for host, namespace in self.namespaces.items():
                _ip("-n", self.switch, "link", "add", f"v-{host}", "type", "veth", "peer", "name", "eth0",
                    "netns", namespace)
                self._sysctl(namespace, "net.ipv6.conf.eth0.disable_ipv6=1")
                _ip("-n", self.switch, "link", "set", f"v-{host}", "master", "br0")
                _ip("-n", self.switch, "link", "set", f"v-{host}", "up")
                _ip("-n", namespace, "addr", "add", f"{self.address(host)}/{SUBNET.prefixlen}", "dev", "eth0")
                _ip("-n", namespace, "link", "set", "eth0", "up")
        except BaseException:
            self.close()
            raise
        log.info("lab up: %s", ", ".join(f"{h} {self.address(h)} ({n})" for h, n in self.namespaces.items()))
        return self

    @staticmethod
    def _sysctl(namespace: str, *settings: str) -> None:
        result = subprocess.run(["ip", "netns", "exec", namespace, "sysctl", "-q", "-w", *settings],
                                capture_output=True, text=True, timeout=30, check=False)
        if result.returncode != 0:
            raise LabError(f"sysctl {' '.join(settings)} in {namespace}: {result.stderr.strip()}")

    def close(self) -> None:
        """Kill what still runs in the namespaces and delete them (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for namespace in reversed(self._made):
            _kill_in(namespace)
        for namespace in reversed(self._made):
            _ip("netns", "del", namespace, check=False)
        self._made.clear()
        with contextlib.suppress(Exception):
            atexit.unregister(self.close)

    def __enter__(self) -> Lab:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
