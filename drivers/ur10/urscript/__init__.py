"""The URScript program the ``rtde`` backend runs on the UR controller, filled with the driver's settings.

``htmpc_speedj.script`` reads six joint speeds, an acceleration and a command counter from the RTDE input
registers, calls ``speedj`` while the counter changes, and stops the arm with ``stopj`` when it has not
changed for the watchdog time. Its ``{{NAME}}`` fields are filled by :func:`speedj_program`.
"""

from __future__ import annotations

import re
from pathlib import Path

from drivers.errors import DriverError

PROGRAM_FILE = Path(__file__).with_name("htmpc_speedj.script")

_FIELD = re.compile(r"\{\{([A-Z_]+)\}\}")


def speedj_program(*, speed_register: int, counter_register: int, watchdog_s: float, stop_accel_rad_s2: float,
                   step_s: float) -> str:
    """The program text with its fields filled.

    speed_register: first input double register (speeds, then the acceleration); counter_register: the input
    int register of the counter (echoed on the output int register of the same number); watchdog_s [s];
    stop_accel_rad_s2: the ``stopj`` deceleration [rad/s^2]; step_s: the controller's period [s].
    """
    values = {
        "SPEED_REG": str(int(speed_register)),
        "COUNTER_REG": str(int(counter_register)),
        "WATCHDOG_S": repr(float(watchdog_s)),
        "STOP_ACCEL": repr(float(stop_accel_rad_s2)),
        "STEP_S": repr(float(step_s)),
    }
    template = PROGRAM_FILE.read_text(encoding="utf-8")
    missing = sorted(set(_FIELD.findall(template)) - set(values))
    if missing:
        raise DriverError(f"{PROGRAM_FILE.name}: no value for the fields {', '.join(missing)}")
    return _FIELD.sub(lambda m: values[m.group(1)], template)
