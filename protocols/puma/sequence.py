"""What the real Puma host driver sends, in order: the configuration sequence and the periodic requests.

Facts from ``puma_motor_driver/src/driver.cpp`` (``configureParams``/``verifyParams``) and
``src/multi_puma_node.cpp`` (``run``), ROS 2 version 1.0.1; the code is not copied, only what goes on the bus.

Configuration, one step at a time per driver: each cycle the host *writes* the step's value and then
*requests* it back; the step is done when the reply matches, and the next begins:

1. power flag: write ``StatusPower`` = 1, request it; done when the reply is 0 (the flag is cleared);
2. position reference: write ``PositionReference`` = ENCODER; done when read back equal;
3. speed reference: write ``SpeedReference`` = QUADRATURE_ENCODER;
4. encoder counts: write ``EncoderLines`` = the counts per revolution (1024 here);
5. closed loop: send ``SpeedEnable`` (no data), request ``StatusControlMode``; done when it is SPEED;
6. control mode: the mode's enable again (``SpeedEnable`` in speed mode); done when the mode matches;
7.-9. gains: write ``SpeedP``, ``SpeedI``, ``SpeedD`` (16.16); done when the read-back *bytes* equal the
   encoded gain (truncated toward zero, see ``encoding``).

Then, each cycle at ``frequency`` (default 25 Hz): for every driver a request for ``StatusPower`` (a
non-zero power flag means the driver rebooted: every driver is configured again) and a request for the
set-point (``SpeedSet`` in speed mode); the speed commands are ``SpeedSet`` frames with data. No heartbeat
is sent (the call is commented out). The node's defaults: gains P 0.1, I 0.01, D 0, encoder counts 1024,
frequency 25 Hz (its gear-ratio default, 24, is not the Ridgeback's 34.97).

Note: the node's driver also has a request of the feedback values (duty cycle, current, position, speed,
set-point) that ``run`` does not call at this version, and its status publication waits for the bus
voltage, output voltage, temperature, mode and fault, which ``run`` never requests: a host may request
any value at any time, so an emulated driver answers a request for every value frame.
"""

from __future__ import annotations

from typing import Final

from protocols.puma import ids
from protocols.puma.messages import (
    EncoderLines,
    PositionReference,
    PumaMessage,
    Request,
    SpeedD,
    SpeedEnable,
    SpeedI,
    SpeedP,
    SpeedReference,
    SpeedSet,
    StatusControlMode,
    StatusPower,
)

DEFAULT_GAINS: Final = (0.1, 0.01, 0.0)
"""The real node's default speed-loop gains (P, I, D)."""
DEFAULT_FREQUENCY_HZ: Final = 25.0
"""The real node's default cycle rate."""
DEFAULT_ENCODER_COUNTS: Final = 1024
"""The real node's default encoder counts per motor revolution (``multi_puma_node.cpp:34``)."""


def configuration_steps(device: int, gains: tuple[float, float, float] = DEFAULT_GAINS,
                        encoder_counts: int = DEFAULT_ENCODER_COUNTS) -> list[tuple[PumaMessage, Request]]:
    """The speed-mode configuration of one driver: (what the host sends, the request that verifies it)."""
    p, i, d = gains
    return [
        (StatusPower(device, 1), Request.of(StatusPower, device)),
        (PositionReference(device, ids.ReferenceSource.ENCODER), Request.of(PositionReference, device)),
        (SpeedReference(device, ids.ReferenceSource.QUADRATURE_ENCODER), Request.of(SpeedReference, device)),
        (EncoderLines(device, encoder_counts), Request.of(EncoderLines, device)),
        (SpeedEnable(device), Request.of(StatusControlMode, device)),
        (SpeedEnable(device), Request.of(StatusControlMode, device)),
        (SpeedP(device, p), Request.of(SpeedP, device)),
        (SpeedI(device, i), Request.of(SpeedI, device)),
        (SpeedD(device, d), Request.of(SpeedD, device)),
    ]


def periodic_requests(device: int) -> list[Request]:
    """What the real node requests of one configured driver every cycle (speed mode)."""
    return [Request.of(StatusPower, device), Request.of(SpeedSet, device)]
