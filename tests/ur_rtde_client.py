"""A line-driven JSON wrapper around SDU ur_rtde, run as a child process by the emulator tests.

ur_rtde's calls hold the GIL (its constructors block in C++ until the first data package), so it cannot
share a process with the emulator's server threads. Each stdin line is ``[object, method, args...]`` with
object one of ``receive``, ``io``, ``dashboard`` (created by ``["open", object, args...]``); each stdout
line is ``{"ok": result}`` or ``{"error": "Type: text"}``.
"""

from __future__ import annotations

import json
import sys
from typing import Any


def _open(kind: str, *args: Any) -> Any:
    if kind == "receive":
        import rtde_receive

        return rtde_receive.RTDEReceiveInterface(*args)
    if kind == "io":
        import rtde_io

        return rtde_io.RTDEIOInterface(*args)
    if kind == "dashboard":
        import dashboard_client

        client = dashboard_client.DashboardClient(*args)
        client.connect()
        return client
    raise ValueError(f"unknown ur_rtde object {kind!r}")


def main() -> None:
    objects: dict[str, Any] = {}
    for line in sys.stdin:
        request = json.loads(line)
        try:
            if request[0] == "open":
                objects[request[1]] = _open(request[1], *request[2:])
                result: Any = True
            else:
                result = getattr(objects[request[0]], request[1])(*request[2:])
            print(json.dumps({"ok": result}), flush=True)
        except Exception as error:  # reported to the test, which asserts on it
            print(json.dumps({"error": f"{type(error).__name__}: {error}"}), flush=True)


if __name__ == "__main__":
    main()
