"""What the capture systems' backends (``natnet``, ``vrpn``) share: their ``--probe``.

:meth:`CaptureBackend.probe` (``htmpc-stack check``) connects the configured backend without a bus, waits for frames
and says which bodies it tracks. Nothing is published. No frame, or none with the base, within
:data:`PROBE_WAIT_S` raises :class:`~stackbase.errors.DeviceError`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final

from mocap_bridge.backend import MocapBackend
from mocap_bridge.backend_settings import CaptureSettings
from stackbase.errors import DeviceError

PROBE_WAIT_S: Final = 3.0
"""How long ``--probe`` waits for a frame that shows the base [s]."""


@dataclass(frozen=True)
class _ProbeHost:
    """What a capture backend needs of its node, for ``--probe`` (no bus)."""

    log: logging.Logger
    now_ns: Callable[[], int] = time.time_ns


class CaptureBackend(MocapBackend):
    """A capture system's backend, built as ``cls(node, config)`` with :class:`CaptureSettings` of its own."""

    Settings = CaptureSettings

    @classmethod
    def probe(cls, config: Any) -> list[str]:
        """Connect, wait for a frame with the base; the base's pose and the bodies tracked (see the module)."""
        base_body = cls.Settings.of(config).base_body
        backend = cls(_ProbeHost(logging.getLogger(f"probe.{config.name}")), config)  # type: ignore[call-arg]
        seen: dict[str, bool] = {}
        base: tuple[float, float, float] | None = None
        try:
            deadline = time.monotonic() + PROBE_WAIT_S
            while time.monotonic() < deadline and base is None:
                frame = backend.read()
                if frame is None:
                    time.sleep(0.02)
                    continue
                base = frame.base if frame.base is not None else base
                seen.update(dict.fromkeys(frame.bodies, True))
                seen.update(dict.fromkeys((n for n in frame.lost if n != base_body), False))
        finally:
            backend.close()
        if base is None:
            raise DeviceError(f"{config.backend}: no frame tracking the base body {base_body!r} within "
                              f"{PROBE_WAIT_S:g} s (bodies seen: {', '.join(sorted(seen)) or 'none'})")
        tracked = sorted(n for n, ok in seen.items() if ok)
        lost = sorted(n for n, ok in seen.items() if not ok)
        return [f"{config.backend}: base {base_body!r} at x {base[0]:.3f} m, y {base[1]:.3f} m, "
                f"yaw {base[2]:.3f} rad; bodies tracked: {', '.join(tracked) or 'none'}"
                + (f"; not tracked: {', '.join(lost)}" if lost else "")]
