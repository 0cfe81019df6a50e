"""The project's error hierarchy: one base class, typed configuration, input and device errors.

Every failure the project diagnoses raises a subclass of :class:`StackError`, so a process can tell a
diagnosed failure (reported in one sentence) from a bug (reported with its traceback). The packages
add their own subclasses (``SolverError`` in the controller, ``PlantError`` in the plant, ...).
"""

from __future__ import annotations


class StackError(Exception):
    """Base class of every error the project raises on purpose."""


class ConfigError(StackError, ValueError):
    """A configuration is invalid: a profile, a mission, a node setting or a library parameter."""


class InputError(StackError, ValueError):
    """A run-time input is malformed: wrong shape, NaN/Inf, or outside its declared range."""


class DescriptionError(StackError):
    """The robot description cannot be loaded (e.g. the UR10 URDF is not installed)."""


class DeviceError(StackError):
    """A device could not be reached or started: a controller that does not answer within its start-up time,
    or a robot that does not become ready.

    Not a configuration error: the same settings may work once the device is on. A process that cannot start
    for this reason exits with its own status (see :func:`htmpc_stack.launch.node_main`).
    """
