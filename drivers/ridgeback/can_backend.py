"""Ridgeback backend ``can``: the base's four Puma motor drivers on a CAN bus, through python-can.

The settings are :class:`~drivers.ridgeback.can_settings.CanSettings` (the profile's ``can`` section).
The bus is ``can.Bus(interface=interface, channel=channel, bitrate=bitrate, **options)``
(``socketcan``/``can0`` on the robot; ``slcan_tcp`` (:mod:`drivers.ridgeback.slcan_tcp_bus`) or ``socketcand``
against an emulated bus); docs/RIDGEBACK_CAN.md lists the facts and their sources.

The decisions are :class:`~drivers.ridgeback.puma_logic.PumaBaseLogic` (configuration, feedback, silence, faults,
set-point pacing, readings, odometry: see its docstring); this module is the shell around it: the bus, and two
threads. A *receive* thread reads the bus and hands each frame to the logic with its arrival (the interface's
stamp: the kernel's on socketcan, the adapter's on ``slcan_tcp``; else when it was read), and tells it when nothing
is left to read; a *cycle* thread runs :meth:`~PumaBaseLogic.cycle` at ``status_rate_hz`` and re-opens a lost bus.
:meth:`send` hands the twist to the logic, which turns it into four ``SpeedSet`` frames (FL, FR, RL, RR) at most once
a cycle. One lock guards the logic; frames are put on the bus outside it, one at a time.

Start-up (in the constructor, bounded by ``startup_timeout_s``): the bus is opened, again every
``reconnect_period_s`` while python-can cannot open it (the device link, :class:`drivers.device_link.DeviceLink`,
which also re-opens a lost bus); then every driver is configured by
:func:`protocols.puma.sequence.configuration_steps`, one step per cycle; a driver that has not verified its last step
by ``startup_timeout_s`` fails the start with a :class:`DeviceError` naming the wheel, its device number and the
step it was at. The backend commands once all four are configured and each has reported a fault status of zero.

Faults (the logic's): a driver's fault status, a silent driver, a power flag set with
``on_power_reset: fault``, an error frame, and an exception from python-can (the bus is down: it is shut down and
re-opened every ``reconnect_period_s``). On a fault the backend sends a zero set-point to every driver still
answering, then no more set-points; :attr:`executing` is False and :meth:`fault` says which wheel and why. With
``resume_after_fault`` it re-configures the four drivers once all four answer without a fault, then commands again.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Final

import can
import numpy as np
from numpy.typing import NDArray

from drivers.device_link import Deadline, DeviceLink
from drivers.ridgeback.backend import BaseBackend, BaseReading
from drivers.ridgeback.can_settings import SLCAN_TCP, CanSettings
from drivers.ridgeback.config import RidgebackConfig
from drivers.ridgeback.puma_logic import (
    COMMAND_HOLD_S,
    Actions,
    Counters,
    PumaBaseLogic,
    State,
    arrival,
    error_frame_words,
    fault_bit_names,
)
from drivers.ridgeback.slcan_tcp_bus import SlcanTcpBus
from htmpc_stack.node import Node
from htmpc_stack.runtime.clock import SystemClock
from stackbase.errors import DeviceError

__all__ = ["COMMAND_HOLD_S", "CanBaseBackend", "State", "error_frame_words", "fault_bit_names", "open_bus"]

BUS_DOWN: Final = (can.CanError, OSError)
"""What python-can raises when the bus cannot be opened: tried again every ``reconnect_period_s``."""
RECEIVE_TIMEOUT_S: Final = 0.05
"""The receive thread's ``bus.recv`` timeout [s]: how soon it notices :meth:`~CanBaseBackend.close`."""


def open_bus(settings: CanSettings) -> can.BusABC:
    """The CAN bus of the settings: :class:`SlcanTcpBus` for ``slcan_tcp``, else python-can's ``can.Bus``."""
    s = settings
    if s.interface == SLCAN_TCP:
        return SlcanTcpBus(s.channel, bitrate=s.bitrate, **s.options)
    return can.Bus(interface=s.interface, channel=s.channel, bitrate=s.bitrate, **s.options)


class CanBaseBackend(BaseBackend):
    """The Ridgeback's four Puma drivers over python-can; see the module docstring."""

    announces_readings = True
    Settings = CanSettings

    def __init__(self, node: Node, driver_config: RidgebackConfig) -> None:
        self._log: logging.Logger = node.log
        config = self._config = CanSettings.of(driver_config)
        self._period_s = 1.0 / config.status_rate_hz
        self._lock = threading.Lock()  # the logic and the bus reference
        self._send_lock = threading.Lock()  # one frame at a time on the bus
        self._stop = threading.Event()
        self._logic = PumaBaseLogic(config, self._log, time.monotonic())
        self._link = DeviceLink(f"the CAN bus {config.bus_name}", lambda: open_bus(config),
                                period_s=config.reconnect_period_s, log=self._log, clock=SystemClock(),
                                wait=self._stop.wait, unreachable=BUS_DOWN, reconnecting_on=BUS_DOWN,
                                failed="cannot be opened")
        self.sent_commands = 0
        """Commands that put set-points on the bus (four frames each)."""
        self._bus: can.BusABC | None = None
        deadline = Deadline.after(config.startup_timeout_s, SystemClock())
        self._bus = self._link.start(deadline)
        with self._lock:
            self._logic.bus_opened(time.monotonic())
        self._receiver = threading.Thread(target=self._receive_loop, name="ridgeback-can-receive", daemon=True)
        self._cycler = threading.Thread(target=self._cycle_loop, name="ridgeback-can-cycle", daemon=True)
        self._receiver.start()
        self._cycler.start()
        try:
            self._wait_configured(deadline)
        except BaseException:
            self.close()
            raise
        with self._lock:
            self._logic.starting = False
        self._log.info("the four Puma drivers are configured (gains P %g, I %g, D %g, %d encoder lines; feedback %s, "
                       "%g Hz)", *config.speed_gains, config.encoder_counts, config.feedback, config.status_rate_hz)

    # -- the driver's interface ------------------------------------------------------------------------------

    def send(self, velocity: NDArray[np.float64], *, stamp_ns: int | None = None, source_stamp_ns: int = 0) -> None:
        """Set the four drivers' speeds for the base twist (vx, vy, wz); nothing while not executing."""
        with self._lock:
            actions = self._logic.command(velocity, time.monotonic())
        if actions.frames and self._send_frames(actions.frames):
            self.sent_commands += 1

    def read(self) -> BaseReading | None:
        return None  # readings are announced as they arrive

    def fault(self) -> str | None:
        """The current fault (the first cause, then what is wrong now if that differs); None while not faulted."""
        with self._lock:
            return self._logic.fault(time.monotonic())

    @property
    def executing(self) -> bool:
        """Sends reach the drivers only while commanding (see :class:`VelocityBackend`)."""
        with self._lock:
            return self._logic.executing

    @property
    def state(self) -> State:
        with self._lock:
            return self._logic.state

    @property
    def odometry(self) -> tuple[float, float, float]:
        """The pose (x [m], y [m], yaw [rad]) integrated from the wheel positions, from the pose at start."""
        with self._lock:
            return self._logic.odometry

    @property
    def counters(self) -> Counters:
        """What the backend sent and saw (a copy)."""
        with self._lock:
            return Counters(**vars(self._logic.counters))

    @classmethod
    def probe(cls, config: RidgebackConfig) -> list[str]:
        """``--probe``: the four Puma drivers asked for their status (:mod:`drivers.ridgeback.can_probe`)."""
        from drivers.ridgeback.can_probe import probe as probe_drivers

        return probe_drivers(config)

    @property
    def logic(self) -> PumaBaseLogic:
        """The decisions (for tests; hold no reference across threads)."""
        return self._logic

    def close(self) -> None:
        self._stop.set()
        for thread in (getattr(self, "_cycler", None), getattr(self, "_receiver", None)):
            if thread is not None and thread.is_alive() and thread is not threading.current_thread():
                thread.join(timeout=2.0)
        with self._lock:
            bus, self._bus = self._bus, None
            if self._logic.state is State.COMMANDING:
                self._logic.state = State.FAULTED
        if bus is not None:
            bus.shutdown()

    # -- start-up --------------------------------------------------------------------------------------------

    def _wait_configured(self, deadline: Deadline) -> None:
        while True:
            with self._lock:
                if self._logic.configured:
                    return
            if deadline.passed(time.monotonic()):
                break
            time.sleep(min(0.01, self._period_s))
        with self._lock:
            missing = self._logic.start_problems()
        raise DeviceError(f"the Puma drivers did not answer their configuration within startup_timeout_s "
                          f"{self._config.startup_timeout_s:g} s on {self._config.bus_name}: "
                          f"{'; '.join(missing)}")

    # -- the cycle thread ------------------------------------------------------------------------------------

    def _cycle_loop(self) -> None:
        next_s = time.monotonic()
        while not self._stop.is_set():
            try:
                self._cycle(time.monotonic())
            except Exception:  # the thread lives on
                self._log.exception("Ridgeback CAN cycle failed")
            next_s += self._period_s
            delay = next_s - time.monotonic()
            if delay < -self._period_s:  # late by more than a cycle (a loaded machine): no burst to catch up
                next_s = time.monotonic()
                delay = 0.0
            self._stop.wait(max(0.0, delay))

    def _cycle(self, now: float) -> None:
        with self._lock:
            bus = self._bus
            actions = self._logic.cycle(now) if bus is not None else Actions()
        if bus is None:
            self._reopen(now)
            return
        self._send_frames(actions.frames)

    def _reopen(self, now: float) -> None:
        bus = self._link.reconnect(now)
        if bus is None:
            return
        with self._lock:
            self._bus = bus
            self._logic.bus_opened(time.monotonic())
        self._log.warning("re-opened the CAN bus %s; commanding %s", self._config.bus_name,
                          "once the four drivers answer without a fault"
                          if self._config.resume_after_fault else "not resumed (resume_after_fault: false)")

    # -- the receive thread ----------------------------------------------------------------------------------

    def _receive_loop(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                bus = self._bus
            if bus is None:
                self._stop.wait(self._period_s)
                continue
            try:
                msg = bus.recv(timeout=RECEIVE_TIMEOUT_S)
            except (can.CanError, OSError, ValueError) as error:  # the bus is down (a closed socket: ValueError)
                if not self._stop.is_set():
                    self._lost(bus, f"receive failed: {error}")
                continue
            now = time.monotonic()
            if msg is None:
                with self._lock:
                    self._logic.idle(now)
                continue
            try:
                self._on_message(msg, now)
            except Exception:  # the thread lives on
                self._log.exception("Ridgeback CAN frame handling failed")

    def _on_message(self, msg: can.Message, now: float) -> None:
        now_wall = time.time()
        arrived = arrival(now, now_wall, msg.timestamp or None)
        stamp_ns = int((now_wall - (now - arrived)) * 1e9)
        with self._lock:
            actions = self._logic.frame(msg.arbitration_id, bytes(msg.data), arrival_s=arrived, stamp_ns=stamp_ns,
                                        now_s=now, is_extended=msg.is_extended_id, is_remote=msg.is_remote_frame,
                                        is_error=msg.is_error_frame)
        self._send_frames(actions.frames)
        if actions.reading is not None:
            self.announce(actions.reading)

    # -- the bus ---------------------------------------------------------------------------------------------

    def _lost(self, bus: can.BusABC, why: str) -> None:
        with self._lock:
            if self._bus is bus:
                self._bus = None
            self._link.lost(time.monotonic())
            self._logic.bus_lost(why, time.monotonic())
        try:
            bus.shutdown()
        except Exception as error:  # already broken
            self._log.debug("CAN bus shutdown: %s", error)

    def _send_frames(self, frames: list[tuple[int, bytes]]) -> bool:
        """Put ``frames`` on the bus in order; False (and the bus lost) if python-can fails."""
        with self._lock:
            bus = self._bus
        if bus is None or not frames:
            return False
        try:
            with self._send_lock:
                for arbitration_id, data in frames:
                    bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=True))
        except (can.CanError, OSError, ValueError) as error:
            if not self._stop.is_set():
                self._lost(bus, f"send failed: {error}")
            return False
        return True
