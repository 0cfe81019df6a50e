"""Optional interactive view of a running plant (MuJoCo's passive viewer); the plant is headless.

Usage on a machine with a display (on macOS run under ``mjpython``)::

    with launch_viewer(plant) as viewer:
        while viewer.is_running():
            with viewer.lock():
                plant.step(5)
            viewer.sync()
            pacer.wait()
"""

import os
from typing import TYPE_CHECKING

from simplant.errors import PlantError
from simplant.plant import Plant

if TYPE_CHECKING:
    import mujoco.viewer

_DISPLAY_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY")


def has_display() -> bool:
    """True if an X11 or Wayland display is advertised in the environment."""
    return any(os.environ.get(name) for name in _DISPLAY_VARIABLES)


def launch_viewer(plant: Plant) -> "mujoco.viewer.Handle":
    """Open a passive viewer on ``plant``; the caller steps the plant and calls ``sync()``.

    Raises PlantError if there is no display (neither DISPLAY nor WAYLAND_DISPLAY is set).
    """
    if not has_display():
        raise PlantError(
            f"no display to open the viewer ({' and '.join(_DISPLAY_VARIABLES)} are unset); "
            "the plant runs headless without it"
        )
    import mujoco.viewer  # imported here: it loads the GUI stack, which headless runs never need

    return mujoco.viewer.launch_passive(plant.mj_model, plant.mj_data)
