"""``htmpc-stack check`` for the Ridgeback's ``can`` backend: are the four Puma drivers on the bus, and how are they?

:func:`probe` opens the bus with the profile's settings (its ``can`` section: ``interface``, ``channel``, ``bitrate``,
``options``), asks each of the four drivers (FL 5, FR 4, RL 2, RR 3) for its power flag, fault status,
speed and bus voltage (requests only: no configuration step, no set-point, nothing moves), repeats the
requests not yet answered every :data:`PROBE_RESEND_S` for up to :data:`PROBE_WAIT_S`, and returns one line per
wheel. A wheel that answered none of them raises :class:`~stackbase.errors.DeviceError` naming it (and the
ones that did answer), as does a bus that cannot be opened; ``--probe`` then exits 3.
"""

from __future__ import annotations

import time
from typing import Final

import can

from drivers.ridgeback.can_backend import fault_bit_names, open_bus
from drivers.ridgeback.can_settings import CanSettings
from drivers.ridgeback.config import RidgebackConfig
from drivers.ridgeback.wiring import DEVICE_NUMBER
from mm_description.mecanum import WHEEL_ORDER, Wheel
from protocols.puma.errors import PumaProtocolError
from protocols.puma.messages import Request, StatusBusVoltage, StatusFault, StatusPower, StatusSpeed, decode
from stackbase.errors import DeviceError

PROBE_WAIT_S: Final = 1.5
"""How long the probe waits for the four drivers' answers [s]."""
PROBE_RESEND_S: Final = 0.25
"""The unanswered requests are sent again this often [s] (a frame lost on a busy bus is not a missing driver)."""
PROBE_VALUES: Final = (StatusPower, StatusFault, StatusSpeed, StatusBusVoltage)


def _describe(wheel: Wheel, device: int, values: dict[type, float]) -> str:
    parts = [f"{wheel.name} device {device}: answering"]
    if StatusFault in values:
        bits = int(values[StatusFault])
        parts.append(f"fault 0x{bits:02X}" + (f" ({fault_bit_names(bits)})" if bits else ""))
    if StatusPower in values:
        flag = int(values[StatusPower])
        parts.append(f"power flag {flag}" + (" (powered up since the last configuration)" if flag else ""))
    if StatusSpeed in values:
        parts.append(f"speed {values[StatusSpeed]:.1f} RPM")
    if StatusBusVoltage in values:
        parts.append(f"bus {values[StatusBusVoltage]:.1f} V")
    missing = [t.__name__ for t in PROBE_VALUES if t not in values]
    if missing:
        parts.append(f"no answer to {', '.join(missing)}")
    return ", ".join(parts)


def probe(config: RidgebackConfig, wait_s: float = PROBE_WAIT_S) -> list[str]:
    """The four wheel drivers' answers, one line each; DeviceError if the bus cannot be opened or a driver is
    silent. Only requests are sent: nothing is configured or commanded."""
    settings = CanSettings.of(config)
    where = f"CAN bus {settings.bus_name}"
    try:
        bus = open_bus(settings)
    except (can.CanError, OSError, ValueError) as error:
        raise DeviceError(f"the {where} cannot be opened: {error}") from None
    devices = {DEVICE_NUMBER[w]: w for w in WHEEL_ORDER}
    answers: dict[int, dict[type, float]] = {d: {} for d in devices}
    try:
        deadline = time.monotonic() + wait_s
        next_send = time.monotonic()
        while time.monotonic() < deadline:
            now = time.monotonic()
            if now >= next_send:
                next_send = now + PROBE_RESEND_S
                for device, got in answers.items():
                    for value in PROBE_VALUES:
                        if value not in got:
                            arbitration_id, data = Request.of(value, device).to_frame()
                            bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=True))
            msg = bus.recv(timeout=min(0.05, max(0.0, deadline - now)))
            if msg is None or msg.is_error_frame or not msg.is_extended_id or not msg.data:
                continue
            try:
                message = decode(msg.arbitration_id, bytes(msg.data))
            except PumaProtocolError:
                continue
            if isinstance(message, PROBE_VALUES) and message.device in answers:
                answers[message.device][type(message)] = float(message.value)
            if all(len(got) == len(PROBE_VALUES) for got in answers.values()):
                break
    except (can.CanError, OSError, ValueError) as error:
        raise DeviceError(f"the {where} failed during the probe: {error}") from None
    finally:
        bus.shutdown()
    lines = [_describe(devices[d], d, got) for d, got in answers.items() if got]
    silent = [f"{devices[d].name} (device {d})" for d, got in answers.items() if not got]
    if silent:
        raise DeviceError(f"{where}: no answer within {wait_s:g} s from {', '.join(silent)}"
                          + (f" (answering: {'; '.join(lines)})" if lines else ""))
    return [f"{where}: the four Puma drivers answer", *lines]
