"""The project's error hierarchy: one base class, typed configuration, input and device errors.

Every failure the project diagnoses raises a subclass of :class:`StackError`, so a process can tell a
diagnosed failure (reported in one sentence) from a bug (reported with its traceback). The packages
add their own subclasses (``SolverError`` in the controller, ``PlantError`` in the plant, ...).

Each kind carries the exit status and the label a process that fails to start with it reports
(``<name>: <label>: <message>``, :func:`exit_of`): a configuration error (2) will fail again with the
same settings, an unreachable device (3) may work once the device is on, a missing robot description
(5) wants an installation, bad input at start-up (6) a file mended; any other diagnosed failure (4),
such as a MuJoCo scene that does not compile, is a start-up failure. ``ConfigError`` and ``InputError``
are also ``ValueError`` for callers that catch those; the exit status follows the kind, never that.
"""

from __future__ import annotations


class StackError(Exception):
    """Base class of every error the project raises on purpose."""

    exit_status = 4
    label = "start-up failed"


class ConfigError(StackError, ValueError):
    """A configuration is invalid: a profile, a mission, a node setting or a library parameter."""

    exit_status = 2
    label = "configuration error"


class SettingError(ConfigError):
    """A setting's value is invalid; the error names the setting.

    ``path`` is where the setting is (``("rtde", "port")`` in a nested group of settings, ``("prepare", 0)`` an
    item of a list), ``field`` its dotted form (``rtde.port``, ``prepare[0]``) and ``detail`` what is wrong;
    the text is ``f"{field} {detail}"``: ``watchdog_s 0.001: expected a finite number >= 0.008 [s]``. A
    profile loader reports the file and line of the setting from ``path``, never from the text.
    """

    def __init__(self, path: str | int | tuple[str | int, ...], detail: str) -> None:
        """``path``: the setting's path, or its dotted name (``"rtde.port"`` is the path ``("rtde", "port")``)."""
        self.path: tuple[str | int, ...] = (path if isinstance(path, tuple)
                                            else tuple(path.split(".")) if isinstance(path, str) else (path,))
        self.detail = detail
        super().__init__(f"{self.field} {detail}" if self.path else detail)

    @property
    def field(self) -> str:
        """The dotted path: ``rtde.port``, ``prepare[0][1]``."""
        return dotted(self.path)

    def within(self, *prefix: str | int) -> SettingError:
        """The same error for the setting seen from ``prefix`` (the group of settings that holds it)."""
        return SettingError((*prefix, *self.path), self.detail)

    def __reduce__(self) -> tuple[type[SettingError], tuple[tuple[str | int, ...], str]]:
        return SettingError, (self.path, self.detail)


def dotted(path: tuple[str | int, ...]) -> str:
    """``("rtde", "port")`` as ``rtde.port``, ``("prepare", 0, 1)`` as ``prepare[0][1]``."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


class InputError(StackError, ValueError):
    """A run-time input is malformed: wrong shape, NaN/Inf, or outside its declared range."""

    exit_status = 6
    label = "bad input"


class DescriptionError(StackError):
    """The robot description cannot be loaded (e.g. the UR10 URDF is not installed)."""

    exit_status = 5
    label = "robot description missing"


class DeviceError(StackError):
    """A device could not be reached or started: a controller that does not answer within its start-up time,
    or a robot that does not become ready.

    Not a configuration error: the same settings may work once the device is on. A process that cannot start
    for this reason exits with its own status (see :func:`htmpc_stack.launch.node_main`).
    """

    exit_status = 3
    label = "device unreachable"


def exit_of(exc: BaseException) -> tuple[int, str]:
    """The exit status and label of a process that could not start because of ``exc``.

    A :class:`StackError` gives its kind's; an ``OSError`` is a device that could not be reached; any other
    ``ValueError`` (a check outside the project's hierarchy) counts as a configuration error.
    """
    if isinstance(exc, StackError):
        return type(exc).exit_status, type(exc).label
    if isinstance(exc, OSError):
        return DeviceError.exit_status, DeviceError.label
    if isinstance(exc, ValueError):
        return ConfigError.exit_status, ConfigError.label
    raise TypeError(f"{type(exc).__name__} is not a diagnosed start-up failure") from exc
