"""``htmpc-stack bench --hosts``: the bench (:mod:`htmpc_stack.bench`) on one machine and across two, open and with
TLS and access control, one after the other in the same run.

Four runs of the simulated stack at the same control rate, each measured for the same duration:

* one host, open bus: the ``sim`` profile on a free loopback port, as ``htmpc-stack bench`` runs it;
* one host, TLS: the same with ``security:`` (every process a client of the router over TLS with mutual
  authentication, the router enforcing the access control rules), certificates made for the run;
* two hosts, open bus, and two hosts, TLS: network namespaces of a :class:`~htmpc_stack.netns.Lab` for a robot
  (the router, simplant, the drivers and the motion-capture bridge, ``htmpc-stack up --host robot``) and a compute
  machine (its router, linked to the robot's, the controller and the planner, and the bench's measuring side,
  ``htmpc-stack bench --profile P --host compute``).

Across the hosts, the state -> command latency includes the state's trip from the robot to the controller and the
command's stamp is the controller's: the namespaces share one clock, so the figures carry no clock offset (on
real machines they would carry the offset chrony leaves, docs/DEPLOYMENT.md). Needs root and ``ip netns`` for the
two-host runs and the ``cryptography`` certificates of :mod:`htmpc_stack.security.certs` for the TLS ones.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

import yaml

from htmpc_stack import netns
from htmpc_stack.bench import SIM_PROFILE, free_port, run_bench
from htmpc_stack.profile import Profile, derive_profile
from htmpc_stack.zconfig import loopback_endpoint

ROUTER_PORT = 7447
"""The routers' port in the lab (each namespace has its own ports)."""
ROBOT = ("simplant", "ur10", "ridgeback", "mocap")
"""What the robot's machine runs (beside its router); the controller and the planner run on the compute one."""
RUNS = ("one host", "one host, TLS", "two hosts", "two hosts, TLS")


def hosts_raw(lab: netns.Lab) -> dict[str, Any]:
    """the ``sim`` profile with a ``hosts:`` section: the robot's and the compute machine's share (lab addresses)."""
    raw = yaml.safe_load(SIM_PROFILE.read_text())
    raw.pop("router")
    router = raw["processes"].pop("router")
    raw["processes"]["router_robot"] = dict(router)
    raw["processes"]["router_compute"] = dict(router)
    raw["groups"] = [["router_robot", "router_compute"], *(g for g in raw["groups"] if g != ["router"])]
    others = [n for g in raw["groups"] for n in g if n not in (*ROBOT, "router_robot", "router_compute")]
    raw["hosts"] = {
        "robot": {"router": [f"tcp/{lab.address('robot')}:{ROUTER_PORT}", f"tcp/127.0.0.1:{ROUTER_PORT}"],
                  "processes": ["router_robot", *ROBOT]},
        "compute": {"router": [f"tcp/127.0.0.1:{ROUTER_PORT}"], "connect": ["robot"],
                    "processes": ["router_compute", *others]},
    }
    return raw


def _certs(folder: Path, routers: dict[str, list[str]]) -> Path:
    from htmpc_stack.security.certs import make_certs  # noqa: PLC0415  (cryptography, only for the TLS runs)

    make_certs(folder, routers)
    return folder


def _across(lab: netns.Lab, profile: Profile, duration_s: float, control_rate_hz: float, log_dir: Path,
            startup_timeout_s: float, stop: threading.Event) -> dict[str, Any]:
    """The robot's share in its namespace (``up``), the bench's measuring side in the compute one."""
    cli = [sys.executable, "-m", "stack_cli"]
    with open(log_dir / "robot.out", "wb") as out:
        robot = lab.popen("robot", [*cli, "up", "--profile", str(profile.path), "--host", "robot", "--no-record",
                                    "--log-dir", str(log_dir / "robot"), "--startup-timeout", str(startup_timeout_s)],
                          stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        try:
            bench = lab.popen("compute", [*cli, "bench", "--profile", str(profile.path), "--host", "compute", "--json",
                                          "--duration", str(duration_s), "--control-rate", str(control_rate_hz),
                                          "--log-dir", str(log_dir / "compute"), "--startup-timeout",
                                          str(startup_timeout_s)],
                              stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
            while bench.poll() is None:
                if stop.wait(0.5):
                    bench.send_signal(signal.SIGINT)
            text = bench.stdout.read() if bench.stdout else ""
            if bench.returncode != 0:
                raise RuntimeError(f"the compute host's bench failed (exit {bench.returncode}); its logs: "
                                   f"{log_dir / 'compute'}, the robot's: {log_dir / 'robot.out'}")
            return dict(json.loads(text))
        finally:
            robot.send_signal(signal.SIGINT)
            try:
                robot.wait(timeout=60)
            except subprocess.TimeoutExpired:
                robot.kill()
                robot.wait()


def run_hosts_bench(duration_s: float, control_rate_hz: float, log_dir: Path, startup_timeout_s: float,
                    stop: threading.Event | None = None) -> dict[str, dict[str, Any]]:
    """The four runs of the module docstring, in order; their results by :data:`RUNS` name."""
    stop = stop or threading.Event()
    reason = netns.unavailable()
    if reason is not None:
        raise RuntimeError(f"bench --hosts needs network namespaces: {reason}")
    results: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory(prefix="htmpc-hosts-bench-") as tmp_name:
        tmp = Path(tmp_name)
        folders = {name: log_dir / name.replace(", ", "-").replace(" ", "-") for name in RUNS}
        for folder in folders.values():
            folder.mkdir(parents=True, exist_ok=True)
        _progress(f"bench --hosts: {RUNS[0]}")
        results[RUNS[0]] = run_bench(duration_s, control_rate_hz, folders[RUNS[0]], startup_timeout_s, stop)
        if stop.is_set():
            return results
        _progress(f"bench --hosts: {RUNS[1]}")
        one = derive_profile(SIM_PROFILE, tmp / "one-host-tls.yaml", router=loopback_endpoint(free_port(), "tls"),
                             tls_certs=_certs(tmp / "certs-one", {}))
        results[RUNS[1]] = run_bench(duration_s, control_rate_hz, folders[RUNS[1]], startup_timeout_s, stop,
                                     profile=one)
        with netns.Lab(("robot", "compute")) as lab:
            raw = hosts_raw(lab)
            source = tmp / "sim-hosts.yaml"
            source.write_text(yaml.safe_dump(raw, sort_keys=False))
            certs = _certs(tmp / "certs-hosts", {"robot": [lab.address("robot")], "compute": []})
            for name, tls in ((RUNS[2], None), (RUNS[3], certs)):
                if stop.is_set():
                    break
                _progress(f"bench --hosts: {name} (namespaces {', '.join(lab.namespaces.values())})")
                profile = derive_profile(source, tmp / f"{folders[name].name}.yaml", tls_certs=tls)
                results[name] = _across(lab, profile, duration_s, control_rate_hz, folders[name], startup_timeout_s,
                                        stop)
    return results


def format_hosts_report(results: dict[str, dict[str, Any]]) -> str:
    """The four runs side by side: latency, its overhead beyond the solve, the state's delay, deadline misses."""
    def cell(figures: dict[str, Any] | None) -> str:
        if not figures or figures.get("median") is None:
            return f"{'n/a':>17}"
        return f"{figures['median']:8.2f}{figures['p99']:9.2f}"

    lines = [f"htmpc-stack bench --hosts: {next(iter(results.values()))['duration_s']:.0f} s per run at "
             f"{next(iter(results.values()))['control_rate_hz']:g} Hz" if results else "no run",
             f"  {'':<16}{'latency [ms]':>17}{'overhead [ms]':>17}{'arm state one-way':>19}{'deadline misses':>22}",
             f"  {'':<16}{'median      p99':>17}{'median      p99':>17}{'median      p99':>19}"]
    for name, result in results.items():
        deadline = result["deadline"]
        percent = deadline["miss_percent"]
        misses = f"{deadline['misses']}/{deadline['ticks']} ({'n/a' if percent is None else f'{percent:.2f} %'})"
        lines.append(f"  {name:<16}{cell(result['latency_ms'])}{cell(result['overhead_ms'])}  "
                     f"{cell(result['baseline']['arm_state_one_way_ms'])}{misses:>22}")
    lines.append("  (latency: the newest state sample's stamp to the first command computed from it; overhead: beyond "
                 "the solve; arm state one-way: the UR10 driver's stamp to the bench's receipt, on the controller's "
                 "machine; misses: the controller's control ticks that overran)")
    return "\n".join(lines)


def _progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)
