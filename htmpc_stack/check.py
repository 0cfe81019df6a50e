"""``htmpc-stack check --profile P``: before anything moves, ask every configured device what it is.

The profile's device processes are its ``hardware: true`` processes (the drivers, and on the hil and hardware
profiles the motion-capture bridge). What runs before the first group with a device process (the router,
and on a hil profile the plant and the emulators that stand in for the hardware) is started first by the
:class:`Supervisor`, so the devices have something to answer; nothing after it is (no controller, no
planner, no driver loop). Then each device process's entry point runs with ``--probe``
(``python -m <module> --profile P --name N --probe``, see :func:`htmpc_stack.launch.node_main`): it
connects to its device with its own settings, prints what it found (controller version and robot mode,
wheel drivers answering, bodies tracked) and exits 0, or 3 naming what is missing. Nothing is commanded.

The exit status is 0 only if every device answered. With a profile of several ``hosts:``, ``--host NAME``
checks the devices of that machine, starting only that machine's processes before them (its router first).
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from htmpc_stack.profile import Profile
from htmpc_stack.supervisor import Supervisor

PROBE_TIMEOUT_S = 60.0
"""How long one device's probe may take (its own connect timeouts are shorter) [s]."""


@dataclass(frozen=True)
class ProbeResult:
    """What one device process said: its exit status and its output lines (stdout, then stderr)."""

    process: str
    status: int
    lines: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return self.status == 0


def split_profile(profile: Profile, host: str | None = None) -> tuple[Profile, tuple[str, ...]]:
    """The profile cut before its first group with a device process (what :func:`run_check` starts), and
    the device processes in start order; with ``host``, that host's processes only."""
    devices = tuple(name for group in profile.groups for name in group
                    if profile.process(name).hardware and profile.host_of(name) == host)
    first = next((i for i, group in enumerate(profile.groups) if any(n in devices for n in group)),
                 len(profile.groups))
    groups = tuple(own for group in profile.groups[:first]
                   if (own := tuple(n for n in group if profile.host_of(n) == host)))
    return dataclasses.replace(profile, groups=groups), devices


def probe(profile: Profile, name: str, timeout_s: float = PROBE_TIMEOUT_S) -> ProbeResult:
    """Run process ``name``'s entry point with ``--probe`` in a child process."""
    module = profile.process(name).module
    argv = [sys.executable, "-m", module, "--profile", str(profile.path), "--name", name, "--probe",
            "--log-level", "warning"]
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired:
        return ProbeResult(name, 124, (f"{name}: no answer within {timeout_s:g} s",))
    lines = [*done.stdout.splitlines(), *done.stderr.splitlines()]
    return ProbeResult(name, done.returncode, tuple(line for line in lines if line.strip()))


def run_check(profile: Profile, log_dir: Path, startup_timeout_s: float = 120.0,
              host: str | None = None) -> list[ProbeResult]:
    """Start what stands before the devices (of ``host``), probe every device process, stop; the results in order."""
    before, devices = split_profile(profile, profile.check_host(host))
    if not devices:
        return []
    supervisor = (Supervisor(before, log_dir, startup_timeout_s=startup_timeout_s, host=host) if before.groups
                  else None)
    try:
        if supervisor is not None:
            supervisor.start()
        return [probe(profile, name) for name in devices]
    finally:
        if supervisor is not None:
            supervisor.stop()


def format_results(results: list[ProbeResult]) -> list[str]:
    """The check's report for people, one string per line."""
    if not results:
        return ["no device processes in this profile (none is hardware: true): nothing to check"]
    lines = []
    for result in results:
        lines.append(f"{result.process}: {'ok' if result.ok else f'MISSING (exit {result.status})'}")
        lines.extend(f"  {line}" for line in result.lines)
    missing = [r.process for r in results if not r.ok]
    lines.append(f"{len(results) - len(missing)}/{len(results)} devices answered"
                 + (f"; missing: {', '.join(missing)}" if missing else ""))
    return lines
