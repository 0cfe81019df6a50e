"""A client of the UR controller's Dashboard server (TCP 29999): robot state, power, brakes and the program.

Newline-terminated ASCII both ways: the server greets each connection with :data:`GREETING`, then answers
each command line with one reply line, in PolyScope's words (``Robotmode: RUNNING``, ``Powering on``).
Parsing is pure (:func:`parse_robot_mode`, :func:`parse_safety`, :func:`parse_program_state`,
:func:`check_action`) and separate from the socket (:class:`DashboardClient`). A reply that is not the
expected one is a :class:`DriverError` quoting it; no connection, a timeout or a connection closed by the
controller is an :class:`UnreachableError` (a start-up retries those).
"""

from __future__ import annotations

import contextlib
import re
import socket
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from drivers.errors import DriverError, UnreachableError
from drivers.ur10.states import SAFETY_MODE_NAMES, SAFETY_MODES_OK

GREETING = "Connected: Universal Robots Dashboard Server"

ROBOT_MODES = ("NO_CONTROLLER", "DISCONNECTED", "CONFIRM_SAFETY", "BOOTING", "POWER_OFF", "POWER_ON", "IDLE",
               "BACKDRIVE", "RUNNING", "UPDATING_FIRMWARE")
"""What ``robotmode`` may report (``Robotmode: <mode>``)."""

SAFETY_MODES = tuple(SAFETY_MODE_NAMES.values())
"""What ``safetystatus`` (``Safetystatus: <mode>``) and the older ``safetymode`` (``Safetymode: <mode>``) report
(:mod:`drivers.ur10.states`); a name not listed (a newer PolyScope's) is returned as it is: a stop, never NORMAL."""

SAFETY_OK = tuple(SAFETY_MODES_OK.values())
"""Safety modes in which the arm may move."""

_SAFETY_NAME = re.compile(r"[A-Z][A-Z0-9_]*")

PROGRAM_STATES = ("STOPPED", "PLAYING", "PAUSED")
"""What ``programState`` may report (``<state> <program name>``)."""

ACTIONS = {
    "power on": "Powering on",
    "brake release": "Brake releasing",
    "play": "Starting program",
    "stop": "Stopped",
    "unlock protective stop": "Protective stop releasing",
    "close safety popup": "closing safety popup",
}
"""The commands that act, and PolyScope's reply when it does (anything else says why it did not)."""

REMOTE_CONTROL_QUERY_SINCE = (5, 6)
"""``is in remote control`` exists from PolyScope 5.6 (e-Series only): Universal_Robots_Client_Library@c5d1e26c
src/ur/dashboard_client_implementation_g5.cpp:130-132. A CB3 has no Local/Remote mode."""

_POLYSCOPE_VERSION = re.compile(r"URSoftware (\d+)\.(\d+)\.(\d+)\.(\d+)")

MAX_LINE = 4096
"""A reply longer than this without a newline is not the Dashboard's [bytes]."""

T = TypeVar("T")


@dataclass(frozen=True)
class ProgramState:
    """``programState``'s reply: the state and the loaded program's name (empty if it gave none)."""

    state: str
    program: str

    @property
    def playing(self) -> bool:
        return self.state == "PLAYING"


def _field(command: str, reply: str, prefix: str, allowed: tuple[str, ...]) -> str:
    text = reply.strip()
    if text.startswith(prefix):
        value = text[len(prefix):].strip()
        if value in allowed:
            return value
    raise DriverError(f"Dashboard: unexpected reply to {command!r}: {reply!r}")


def parse_robot_mode(reply: str) -> str:
    """``Robotmode: RUNNING`` -> ``RUNNING``."""
    return _field("robotmode", reply, "Robotmode:", ROBOT_MODES)


def not_understood(reply: str) -> bool:
    """The server does not know the command (``could not understand: '...'``; e.g. an old CB3 asked
    ``safetystatus``)."""
    return reply.strip().lower().startswith("could not understand")


def parse_safety(command: str, reply: str) -> str:
    """``Safetystatus: NORMAL`` (to ``safetystatus``) or ``Safetymode: NORMAL`` (to ``safetymode``) -> ``NORMAL``.

    Any upper-case name is taken (the e-Series statuses 14-23, or one of a newer PolyScope); anything else is
    an unexpected reply."""
    prefix = {"safetystatus": "Safetystatus:", "safetymode": "Safetymode:"}.get(command)
    if prefix is None:
        raise DriverError(f"Dashboard: {command!r} is not a safety query (safetystatus, safetymode)")
    text = reply.strip()
    value = text[len(prefix):].strip() if text.startswith(prefix) else ""
    if _SAFETY_NAME.fullmatch(value):
        return value
    raise DriverError(f"Dashboard: unexpected reply to {command!r}: {reply!r}")


def parse_program_state(reply: str) -> ProgramState:
    """``PLAYING htmpc_rtde.urp`` -> ProgramState("PLAYING", "htmpc_rtde.urp")."""
    state, _, program = reply.strip().partition(" ")
    if state not in PROGRAM_STATES:
        raise DriverError(f"Dashboard: unexpected reply to 'programState': {reply!r}")
    return ProgramState(state, program.strip())


def parse_polyscope_version(reply: str) -> tuple[int, int, int, int]:
    """``URSoftware 5.11.1.108318 (Jan 26 2022)`` -> (5, 11, 1, 108318)."""
    found = _POLYSCOPE_VERSION.search(reply)
    if found is None:
        raise DriverError(f"Dashboard: unexpected reply to 'PolyscopeVersion': {reply!r}")
    major, minor, bugfix, build = (int(g) for g in found.groups())
    return major, minor, bugfix, build


def parse_remote_control(reply: str) -> bool | None:
    """``true`` / ``false`` to ``is in remote control``; None from a server that does not know the query (a CB3,
    PolyScope before 5.6)."""
    text = reply.strip()
    if text in ("true", "false"):
        return text == "true"
    if not_understood(text):
        return None
    raise DriverError(f"Dashboard: unexpected reply to 'is in remote control': {reply!r}")


def check_action(command: str, reply: str) -> None:
    """Raise a :class:`DriverError` with the server's words unless ``reply`` says ``command`` was done."""
    expected = ACTIONS.get(command)
    if expected is None:
        raise DriverError(f"Dashboard: {command!r} is not an action ({', '.join(ACTIONS)})")
    if reply.strip() != expected:
        raise DriverError(f"Dashboard: {command!r} not done: {reply.strip()!r} (expected {expected!r})")


def check_greeting(line: str) -> None:
    if not line.strip().startswith(GREETING):
        raise DriverError(f"Dashboard: unexpected greeting {line.strip()!r} (expected {GREETING!r}): "
                          "is this the Dashboard port (29999)?")


class DashboardClient:
    """One connection to the Dashboard server; every call waits at most ``timeout_s`` for its reply line.

    Not thread-safe: one caller at a time.
    """

    def __init__(self, host: str, port: int, *, timeout_s: float) -> None:
        self.where = f"UR Dashboard at {host}:{port}"
        try:
            self._sock = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as error:
            raise UnreachableError(f"{self.where}: cannot connect ({error})") from None
        self._buffer = b""
        try:
            check_greeting(self._line("the greeting"))
        except BaseException:
            self.close()
            raise

    # -- queries ---------------------------------------------------------------------------------------------

    def robot_mode(self) -> str:
        return self._parsed(parse_robot_mode, "robotmode")

    def safety_status(self) -> str:
        """``safetystatus`` (PolyScope 3.11 and later), else ``safetymode`` on a server that does not know it."""
        reply = self.ask("safetystatus")
        if not_understood(reply):
            return self._parsed(lambda r: parse_safety("safetymode", r), "safetymode")
        return self._wrap(lambda: parse_safety("safetystatus", reply))

    def program_state(self) -> ProgramState:
        return self._parsed(parse_program_state, "programState")

    def polyscope_version(self) -> tuple[int, int, int, int]:
        """PolyScope's version: (major, minor, bugfix, build); 3 is a CB3, 5 an e-Series."""
        return self._parsed(parse_polyscope_version, "PolyscopeVersion")

    def remote_control(self) -> bool | None:
        """e-Series from 5.6: whether the pendant is in Remote Control (False: Local mode); None where the server
        does not know the query (a CB3, which has no such mode)."""
        return self._parsed(parse_remote_control, "is in remote control")

    # -- actions ---------------------------------------------------------------------------------------------

    def power_on(self) -> None:
        self._act("power on")

    def brake_release(self) -> None:
        self._act("brake release")

    def play(self) -> None:
        self._act("play")

    def stop(self) -> None:
        self._act("stop")

    def unlock_protective_stop(self) -> None:
        self._act("unlock protective stop")

    def close_safety_popup(self) -> None:
        self._act("close safety popup")

    # -- the line protocol -----------------------------------------------------------------------------------

    def ask(self, command: str) -> str:
        """Send one command line; its reply line, without the newline."""
        try:
            self._sock.sendall(command.encode("ascii") + b"\n")
        except OSError as error:
            raise UnreachableError(f"{self.where}: cannot send {command!r} ({error})") from None
        return self._line(f"the reply to {command!r}")

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._sock.shutdown(socket.SHUT_RDWR)
        with contextlib.suppress(OSError):
            self._sock.close()

    def __enter__(self) -> DashboardClient:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def _line(self, what: str) -> str:
        while b"\n" not in self._buffer:
            if len(self._buffer) > MAX_LINE:
                raise DriverError(f"{self.where}: no newline in {MAX_LINE} bytes: not a Dashboard server")
            try:
                chunk = self._sock.recv(4096)
            except TimeoutError:
                raise UnreachableError(f"{self.where}: nothing within the timeout while waiting for {what}") from None
            except OSError as error:
                raise UnreachableError(f"{self.where}: {error} while waiting for {what}") from None
            if not chunk:
                raise UnreachableError(f"{self.where}: closed the connection while waiting for {what}")
            self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\n", 1)
        return raw.decode("ascii", "replace").rstrip("\r")

    def _act(self, command: str) -> None:
        reply = self.ask(command)
        self._wrap(lambda: check_action(command, reply))

    def _parsed(self, parse: Callable[[str], T], command: str) -> T:
        reply = self.ask(command)
        return self._wrap(lambda: parse(reply))

    def _wrap(self, parse: Callable[[], T]) -> T:
        """Run a parser; its error names this server."""
        try:
            return parse()
        except DriverError as error:
            raise DriverError(f"{self.where}: {str(error).removeprefix('Dashboard: ')}") from None
