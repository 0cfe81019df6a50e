"""The device side of SLCAN: what a Lawicel-style USB-serial CAN adapter answers, as a pure state machine.

One :class:`SlcanAdapter` per host connection. :meth:`SlcanAdapter.handle` takes one decoded line and
returns the bytes to answer and the frame to put on the bus, if any; :meth:`SlcanAdapter.deliver` turns a
frame seen on the bus into the line for the host (nothing while the channel is closed).

Behaviour (Lawicel CANUSB manual, and what python-can 4.6 ``slcan.py`` sends and waits for):

==========  ===========================================================================================
``S<n>``    set the bit rate: ``\\r`` when the channel is closed, ``\\a`` when it is open
``s<xxyy>`` set BTR0/BTR1: likewise (the bit rate is then unknown: ``bitrate`` is None)
``O``/``L`` open the channel (``L``: listen only): ``\\r``, ``\\a`` if it is already open
``C``       close the channel: ``\\r``, ``\\a`` if it is already closed (python-can sends a first ``C``
            before setting the bit rate and ignores that ``\\a``)
``V``       ``V<hw:02d><sw:02d>\\r`` (python-can reads two 2-digit decimal numbers)
``N``       ``N<serial>\\r``
``F``       ``F<flags:02X>\\r`` when open (bit 7 bus error and bit 5 error passive while the bus is
            off), ``\\a`` when closed
``Z0``/``Z1`` timestamps off / on: ``\\r``; with them on, each delivered frame carries the 4-digit
            millisecond timestamp its caller gives (:meth:`SlcanAdapter.deliver`)
empty line  ``\\r`` (python-can writes the empty data-bitrate code of classic CAN)
frame       open and not listen-only and the bus not off: ``Z\\r`` (extended) / ``z\\r`` (standard) and
            the frame goes to the bus; otherwise ``\\a`` and it is dropped
other       ``\\a`` (an unsupported command, CAN FD, a malformed line)
==========  ===========================================================================================

Bus off: SLCAN has no error-frame line (python-can's ``slcan`` never yields an error frame), so a host
sees silence: no frame is delivered, its transmissions are refused with ``\\a`` (which python-can
ignores), and ``F`` reports the bus error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from protocols.can_frame import CanFrame
from protocols.slcan.codec import (
    BEL,
    BITRATE_CODES,
    CR,
    SlcanCommand,
    SlcanItem,
    SlcanLineError,
    StampedFrame,
    encode_command,
    encode_frame,
)
from protocols.slcan.errors import SlcanError

FLAG_ERROR_PASSIVE: Final = 0x20
FLAG_BUS_ERROR: Final = 0x80


@dataclass(frozen=True)
class AdapterResponse:
    """What the adapter answers one line with: bytes for the host, and a frame for the bus (or None)."""

    reply: bytes
    transmit: CanFrame | None = None


class SlcanAdapter:
    """One emulated USB-serial CAN adapter's state: channel open/closed, listen only, bit rate, bus off."""

    def __init__(self, *, hardware_version: int = 1, software_version: int = 1, serial_number: str = "EMU0") -> None:
        if not (0 <= hardware_version <= 99 and 0 <= software_version <= 99):
            raise SlcanError("the versions are two decimal digits each")
        if not serial_number.isascii() or not serial_number.isalnum():
            raise SlcanError(f"the serial number is ASCII letters and digits, got {serial_number!r}")
        self.hardware_version = hardware_version
        self.software_version = software_version
        self.serial_number = serial_number
        self.is_open = False
        self.listen_only = False
        self.bitrate: int | None = None
        self.bus_off = False
        self.timestamps = False
        """``Z1``: each delivered frame carries its receive timestamp."""

    @property
    def status_flags(self) -> int:
        """The ``F`` status flags."""
        return FLAG_BUS_ERROR | FLAG_ERROR_PASSIVE if self.bus_off else 0

    def handle(self, item: SlcanItem) -> AdapterResponse:
        """Answer one decoded line from the host."""
        if isinstance(item, SlcanLineError | StampedFrame):  # a host's frame never carries a timestamp
            return AdapterResponse(BEL)
        if isinstance(item, CanFrame):
            if not self.is_open or self.listen_only or self.bus_off:
                return AdapterResponse(BEL)
            return AdapterResponse(b"Z\r" if item.is_extended else b"z\r", item)
        return AdapterResponse(self._command(item))

    def _command(self, command: SlcanCommand) -> bytes:
        code, argument = command.code, command.argument
        if code == "":
            return CR
        if code in "Ss":
            if self.is_open:
                return BEL
            self.bitrate = BITRATE_CODES[argument] if code == "S" else None
            return CR
        if code in "OL" and not argument:
            if self.is_open:
                return BEL
            self.is_open, self.listen_only = True, code == "L"
            return CR
        if code == "C" and not argument:
            if not self.is_open:
                return BEL
            self.is_open = self.listen_only = False
            return CR
        if code == "V" and not argument:
            return encode_command("V", f"{self.hardware_version:02d}{self.software_version:02d}")
        if code == "N" and not argument:
            return encode_command("N", self.serial_number)
        if code == "F" and not argument:
            return encode_command("F", f"{self.status_flags:02X}") if self.is_open else BEL
        if code == "Z" and argument in ("0", "1"):
            self.timestamps = argument == "1"
            return CR
        return BEL

    def deliver(self, frame: CanFrame, timestamp_ms: int | None = None) -> bytes:
        """The line for a frame seen on the bus (b"" while the channel is closed or the bus is off); with
        timestamps on (``Z1``), stamped with ``timestamp_ms`` (the adapter's millisecond counter modulo 60 000, which
        the caller keeps: this state machine reads no clock)."""
        if not self.is_open or self.bus_off:
            return b""
        return encode_frame(frame, timestamp_ms if self.timestamps else None)
