"""One RTDE client's conversation with the emulated controller, bytes in and bytes out (no socket).

:meth:`RTDESession.receive` takes what the client sent and returns the replies; :meth:`RTDESession.due`
returns the data packages of one control tick. The server owns the socket and calls both; tests call
them directly, so the protocol is checked deterministically.

Behaviour, as the RTDE guide describes the controller: the session speaks protocol 1 until the client
negotiates 2 (versions other than 1 and 2 are refused); an output setup is granted a recipe whose field
types are listed in the reply, an unknown name is ``NOT_FOUND``; an input setup is refused with
``IN_USE`` for a field another client holds (one client may use a field in several of its own recipes, as
ur_rtde does); output and input recipe ids count from 1 separately. Output recipes send at the
requested frequency, rounded to a whole divisor of the control rate (a frequency above the rate, or not
positive, is served at the control rate). Data flows after START and stops after PAUSE; an input data
package names its recipe by the id leading its payload, in protocol 1 too (as UR's clients send it), and is
applied whenever that recipe exists (ur_rtde's IO interface writes without START). A data
package for an unknown recipe or of the wrong size is answered with an error text message and ignored.
A frame that breaks the stream (bad size, unknown type, malformed control package) raises
:class:`~protocols.rtde.errors.RTDEProtocolError`: the server then closes the connection.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from emulators.ur.controller import URController
from protocols.rtde import protocol as rtde
from protocols.rtde.errors import RTDEProtocolError
from protocols.rtde.fields import INPUTS, OUTPUTS
from protocols.rtde.protocol import Packet
from protocols.rtde.types import NOT_FOUND

log = logging.getLogger(__name__)

MAX_SETUP_BYTES = 2048
"""The controller's limit on a setup package's list of field names [bytes]."""

MAX_RECIPES = 255


@dataclass(frozen=True)
class OutputSubscription:
    recipe: rtde.Recipe
    every_n_ticks: int
    requested_hz: float | None = None
    """The frequency the client asked for (None in protocol 1: the control rate)."""


class RTDESession:
    """The state of one client connection: protocol version, recipes, started or paused."""

    def __init__(self, controller: URController, client_id: int, *, rate_hz: float,
                 version: rtde.ControllerVersion, source: str = "RTDE", max_protocol: int = 2) -> None:
        self._controller = controller
        self.client_id = client_id
        self._rate_hz = rate_hz
        self._version = version
        self._max_protocol = max_protocol  # 1: a controller that speaks only protocol 1 (old firmware)
        self._source = source
        self.protocol_version = 1
        self.started = False
        self._reader = rtde.PacketReader(max_size=3 + 8 + MAX_SETUP_BYTES)
        self.outputs: list[OutputSubscription] = []
        self.inputs: dict[int, rtde.Recipe] = {}
        self._next_input_id = 1
        self.received_text: list[rtde.TextMessage] = []
        self.pauses = 0
        """PAUSE requests received."""

    def receive(self, chunk: bytes) -> bytes:
        """Process bytes from the client; return the bytes to send back (replies in order)."""
        replies = bytearray()
        for kind, payload in self._reader.feed(chunk):
            packet = rtde.decode_payload(kind, payload, rtde.Sender.CLIENT, self.protocol_version)
            reply = self._handle(packet)
            if reply is not None:
                replies += rtde.encode(reply, self.protocol_version)
        return bytes(replies)

    def due(self, tick: int) -> bytes:
        """Data packages due on control tick ``tick`` (none unless started)."""
        if not self.started:
            return b""
        out = bytearray()
        for sub in self.outputs:
            if tick % sub.every_n_ticks == 0:
                values = self._controller.values(sub.recipe.names)
                out += rtde.encode(sub.recipe.pack(values), self.protocol_version)
        return bytes(out)

    def close(self) -> None:
        self.started = False
        self._controller.release_inputs(self.client_id)

    def text(self, message: str, level: rtde.MessageLevel = rtde.MessageLevel.INFO) -> bytes:
        """A text message from the controller to this client, in its protocol version."""
        return rtde.encode(rtde.TextMessage(message[:255], self._source, level), self.protocol_version)

    # -- handlers --------------------------------------------------------------------------------------------

    def _handle(self, packet: Packet) -> Packet | None:
        match packet:
            case rtde.RequestProtocolVersion(version):
                accepted = version in (1, 2) and version <= self._max_protocol
                reply = rtde.ProtocolVersionReply(accepted)
                if accepted:
                    # The reply is encoded after the switch; its layout is the same in both versions.
                    self.protocol_version = version
                return reply
            case rtde.GetControllerVersion():
                return self._version
            case rtde.SetupOutputs(names, frequency_hz):
                return self._setup_outputs(names, frequency_hz)
            case rtde.SetupInputs(names):
                return self._setup_inputs(names)
            case rtde.Start():
                self.started = bool(self.outputs or self.inputs)
                return rtde.StartReply(self.started)
            case rtde.Pause():
                self.started = False
                self.pauses += 1
                return rtde.PauseReply(True)
            case rtde.TextMessage() as message:
                log.info("client %d says: %s (%s)", self.client_id, message.message, message.source)
                self.received_text.append(message)
                return None
            case rtde.DataPackage() as package:
                return self._input_data(package)
        raise RTDEProtocolError(f"a client does not send {type(packet).__name__}")

    def _setup_outputs(self, names: tuple[str, ...], frequency_hz: float | None) -> rtde.SetupOutputsReply:
        types = tuple(OUTPUTS[n].value if n in OUTPUTS else NOT_FOUND for n in names)
        if NOT_FOUND in types or len(self.outputs) >= MAX_RECIPES:
            return rtde.SetupOutputsReply(0 if self.protocol_version == 2 else None, types)
        recipe_id = len(self.outputs) + 1 if self.protocol_version == 2 else None
        recipe = rtde.Recipe(recipe_id, names, tuple(OUTPUTS[n] for n in names))
        if self.protocol_version == 1:
            self.outputs.clear()  # protocol 1 has a single output recipe
        every = 1
        if frequency_hz is not None and 0.0 < frequency_hz < self._rate_hz:
            every = max(1, round(self._rate_hz / frequency_hz))
        self.outputs.append(OutputSubscription(recipe, every, frequency_hz))
        return rtde.SetupOutputsReply(recipe_id, types)

    def _setup_inputs(self, names: tuple[str, ...]) -> rtde.SetupInputsReply:
        known = [n for n in names if n in INPUTS]
        verdicts = dict(zip(known, self._controller.claim_inputs(self.client_id, known), strict=True))
        types = tuple(NOT_FOUND if n not in INPUTS else verdicts[n] or INPUTS[n].value for n in names)
        if NOT_FOUND in types or any(verdicts.values()) or self._next_input_id > MAX_RECIPES:
            if not any(verdicts.values()):
                self._reclaim()  # a refused recipe must not keep fields claimed
            return rtde.SetupInputsReply(0, types)
        recipe_id = self._next_input_id
        self._next_input_id += 1
        self.inputs[recipe_id] = rtde.Recipe(recipe_id, names, tuple(INPUTS[n] for n in names))
        return rtde.SetupInputsReply(recipe_id, types)

    def _reclaim(self) -> None:
        """Hold exactly the input fields of the granted recipes."""
        self._controller.release_inputs(self.client_id)
        for recipe in self.inputs.values():
            self._controller.claim_inputs(self.client_id, recipe.names)

    def _input_data(self, package: rtde.DataPackage) -> Packet | None:
        recipe = self.inputs.get(package.recipe_id or 0)  # the id leads a client's package in either protocol
        if recipe is None:
            return rtde.TextMessage(f"RTDE: input data for unknown recipe id {package.recipe_id}", self._source,
                               rtde.MessageLevel.ERROR)
        try:
            values = recipe.unpack(package)
        except RTDEProtocolError as error:
            return rtde.TextMessage(f"RTDE: {error}"[:255], self._source, rtde.MessageLevel.ERROR)
        self._controller.write_inputs(values)
        return None
