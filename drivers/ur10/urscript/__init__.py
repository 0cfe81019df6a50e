"""The URScript program the ``rtde`` backend runs on the UR controller, filled with the driver's settings.

``htmpc_speedj.script`` reads six joint speeds, an acceleration and a command counter from the RTDE input
registers, calls ``speedj`` while the counter changes, and stops the arm with ``stopj`` when it has not
changed for the watchdog time; from the first command on the controller's RTDE watchdog on the counter
stops the program if the counter is not updated at all for the backstop time. Its step is
``get_steptime()``. Its ``{{NAME}}`` fields are filled by :func:`speedj_program`.
"""

from __future__ import annotations

import re
from pathlib import Path

from drivers.errors import DriverError

PROGRAM_FILE = Path(__file__).with_name("htmpc_speedj.script")

_FIELD = re.compile(r"\{\{([A-Z_]+)\}\}")


def speedj_program(*, speed_register: int, counter_register: int, watchdog_s: float, stop_accel_rad_s2: float,
                   backstop_s: float) -> str:
    """The program text with its fields filled.

    speed_register: first input double register (speeds, then the acceleration); counter_register: the input
    int register of the counter (echoed on the output int register of the same number); watchdog_s [s]: the
    program's own counter watchdog; stop_accel_rad_s2: the ``stopj`` deceleration [rad/s^2]; backstop_s [s]: the
    controller's RTDE watchdog on the counter (``rtde_set_watchdog`` at 1 / backstop_s Hz, action stop). The
    program's step is the controller's, ``get_steptime()`` (8 ms CB3, 2 ms e-Series and PolyScope X).
    """
    values = {
        "SPEED_REG": str(int(speed_register)),
        "COUNTER_REG": str(int(counter_register)),
        "COUNTER_FIELD": f"input_int_register_{int(counter_register)}",
        "WATCHDOG_S": repr(float(watchdog_s)),
        "STOP_ACCEL": repr(float(stop_accel_rad_s2)),
        "BACKSTOP_HZ": repr(1.0 / float(backstop_s)),
    }
    template = PROGRAM_FILE.read_text(encoding="utf-8")
    missing = sorted(set(_FIELD.findall(template)) - set(values))
    if missing:
        raise DriverError(f"{PROGRAM_FILE.name}: no value for the fields {', '.join(missing)}")
    return _FIELD.sub(lambda m: values[m.group(1)], template)
