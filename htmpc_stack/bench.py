"""``htmpc-stack bench``: state-to-command latency, the stack's overhead beyond the solve, deadline misses.

The simulated stack (the ``sim`` profile on a free loopback port, the controller at ``control_rate_hz``,
the ``bench`` mission, which keeps a task window busy) is started with the :class:`Supervisor`; the bench
listens on the supervisor's session and computes, per plan:

* latency = stamp of the first command carrying a new ``source_stamp_ns`` minus that stamp [ms]: from
  the newest state sample the plan was computed from to the command it causes;
* solve = ``solve_time_ms`` of the ControllerStatus with the same ``source_stamp_ns``;
* overhead = latency - solve: everything the stack adds (state delivery, wake-up, conversion, publication);
* node overhead = (receipt of that first command) - (receipt of the arm state sample it derives from)
  - solve, both received by the bench's own subscriber, so the transport cancels: what the stack adds
  between a state sample's publication on the bus and the command it causes, beyond the solve (plans
  whose newest input was an arm sample).

Where the overhead goes, from the controller's own stamps in its status (``trigger_received_ns``,
``step_start_ns``), per plan whose step waited for an arm sample; the three parts add up to the overhead:

* to the controller: its receipt of that sample (Zenoh, decoding and validation) minus the
  source stamp (the UR10 driver's stamp of the sample, whose own forwarding from the plant is in it);
* hand-off: the control step's start minus that receipt (the condition variable's wake-up of the control
  thread, the lock it shares with the command loop);
* in the step: the first command's stamp minus the step's start minus the solve (the inputs' snapshot and
  conversion, the plan's first command, its encoding).

The controller's own share (hand-off + in the step, per plan) is checked against the overhead target too:
on this 2-core machine one bus hop between two busy processes costs about as much as the target (the
baselines), and the path from the measurement stamp has two of them and the driver between.

Baselines measured in the same run, on the bench's own subscriber: the one-way delay (receipt minus stamp)
of the plant's raw arm state (``plant/state/arm``: one Zenoh hop, peer to peer) and of the arm joint state the
controller reads (``state/arm/joints``: plant, then the UR10 driver, which forwards it on its own loop).
Deadline misses: the controller's ``deadline_misses`` over the ControllerStatus messages (one per control
tick) in the measurement window. Baseline in the same run: an empty loop at the control rate in its own
process (:mod:`htmpc_stack.timer_baseline`), counting its misses the same way: the share of deadlines the
machine misses with no work at all (on a shared virtual machine, CPU stalls of tens of ms set this floor).
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import zenoh

from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ArmJointState,
    ArmJointVelocityCommand,
    BaseTwistCommand,
    ControllerStatus,
    Message,
    MessageError,
    decode,
)
from htmpc_stack.profile import Profile, derive_profile
from htmpc_stack.profile_recorder import recording_files, recording_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.supervisor import Supervisor
from htmpc_stack.zconfig import loopback_endpoint, open_session

SIM_PROFILE = packaged_profile("sim")
BENCH_MISSION = "bench"
"""planner/missions/bench.yaml: the delivery round, then a long hold that keeps the window busy."""
OVERHEAD_TARGET_MS = 0.5
"""Target: median overhead beyond the solve [ms]."""
MISS_MARGIN_POINTS = 0.5
"""Target: the controller's deadline misses at most this many percentage points above the empty loop's,
measured in the same run [points]."""
NS_PER_MS = 1e6
M = TypeVar("M", bound=Message)


@dataclass(frozen=True)
class PlanTiming:
    """One plan: its source state stamp [ns], its first command's stamp [ns] and its solve time [ms]; when
    its step waited for a sample, that sample's receipt by the controller and the step's start [ns]."""

    source_stamp_ns: int
    command_stamp_ns: int
    solve_ms: float
    trigger_received_ns: int = 0
    step_start_ns: int = 0

    def parts_ms(self) -> tuple[float, float, float] | None:
        """(to the controller, hand-off, in the step beyond the solve) [ms], or None if not measured."""
        if not (self.trigger_received_ns and self.step_start_ns):
            return None
        return ((self.trigger_received_ns - self.source_stamp_ns) / NS_PER_MS,
                (self.step_start_ns - self.trigger_received_ns) / NS_PER_MS,
                (self.command_stamp_ns - self.step_start_ns) / NS_PER_MS - self.solve_ms)

    @property
    def latency_ms(self) -> float:
        """From the newest state sample behind the plan to its first command [ms]."""
        return (self.command_stamp_ns - self.source_stamp_ns) / NS_PER_MS

    @property
    def overhead_ms(self) -> float:
        """Latency beyond the solve [ms]."""
        return self.latency_ms - self.solve_ms


def plan_timings(commands: Iterable[tuple[int, int]],
                 statuses: Iterable[tuple[int, float] | tuple[int, float, int, int]]) -> list[PlanTiming]:
    """Join commands and controller statuses by provenance, one :class:`PlanTiming` per solved plan.

    Args:
        commands: ``(stamp_ns, source_stamp_ns)`` of every command seen (arm and base, any order).
        statuses: ``(source_stamp_ns, solve_time_ms)`` of every ControllerStatus seen, optionally with its
            ``trigger_received_ns`` and ``step_start_ns``.

    A plan counts once its status reports a solve (``source_stamp_ns`` > 0) and a command carries its
    source; its command stamp is the earliest such command's. Sorted by source stamp.
    """
    first: dict[int, int] = {}
    for stamp_ns, source_ns in commands:
        if source_ns > 0 and (source_ns not in first or stamp_ns < first[source_ns]):
            first[source_ns] = stamp_ns
    solves = {status[0]: status[1:] for status in statuses if status[0] > 0}
    return [PlanTiming(source_ns, first[source_ns], *solves[source_ns]) for source_ns in sorted(solves)
            if source_ns in first]


def node_overheads(timings: Iterable[PlanTiming], state_received: dict[int, int],
                   command_received: dict[int, int]) -> list[float]:
    """Per plan whose source is an arm state sample: command receipt - state receipt - solve [ms]."""
    out = []
    for t in timings:
        state_ns, command_ns = state_received.get(t.source_stamp_ns), command_received.get(t.source_stamp_ns)
        if state_ns is not None and command_ns is not None:
            out.append((command_ns - state_ns) / NS_PER_MS - t.solve_ms)
    return out


def stats(values: Iterable[float]) -> dict[str, float | int | None]:
    """Median, 99th percentile (linear interpolation) and count of ``values``; None figures if empty."""
    array = np.asarray(list(values), dtype=float)
    if array.size == 0:
        return {"median": None, "p99": None, "n": 0}
    return {"median": float(np.median(array)), "p99": float(np.percentile(array, 99)), "n": int(array.size)}


def miss_figures(statuses: list[tuple[int, int]]) -> dict[str, float | int | None]:
    """Deadline misses over a window of ControllerStatus ``(seq, deadline_misses)`` (one per control tick):
    misses counted since the first, ticks = statuses after the first (seq span, so lost ones count)."""
    if len(statuses) < 2:
        return {"misses": 0, "ticks": 0, "miss_percent": None}
    ordered = sorted(statuses)
    ticks = ordered[-1][0] - ordered[0][0]
    misses = ordered[-1][1] - ordered[0][1]
    return {"misses": misses, "ticks": ticks, "miss_percent": 100.0 * misses / ticks}


def misses_within_margin(percent: float | None, floor: float | None) -> bool:
    """The controller's miss share ``percent`` is at most :data:`MISS_MARGIN_POINTS` above the empty loop's
    ``floor`` [%]; False when either is unknown."""
    return percent is not None and floor is not None and percent <= floor + MISS_MARGIN_POINTS


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class BusListener:
    """The benches' listening side: subscriptions whose callbacks (on Zenoh's threads) take their receipt time
    first, decode the sample (dropping what does not decode) and hand ``(message, receipt [ns])`` to a handler;
    handlers record under :attr:`lock` while :attr:`recording`, which :meth:`start` and :meth:`stop` switch."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.recording = False
        self._subs: list[Any] = []

    def listen(self, session: zenoh.Session, key: str, msg_type: type[M],
               handler: Callable[[M, int], None]) -> None:
        def callback(sample: zenoh.Sample) -> None:
            received_ns = time.time_ns()
            try:
                message = decode(sample.payload.to_bytes(), msg_type)
            except MessageError:
                return
            handler(message, received_ns)
        self._subs.append(session.declare_subscriber(key, callback))

    def start(self) -> None:
        with self.lock:
            self.recording = True

    def stop(self) -> None:
        with self.lock:
            self.recording = False

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


class Recorder(BusListener):
    """Collects what the bench needs from the bus (commands, controller status, state delays), once started."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        super().__init__()
        self.commands: list[tuple[int, int]] = []
        self.statuses: list[tuple[int, float, int, int]] = []
        self.ticks: list[tuple[int, int]] = []
        self.transport_ms: list[float] = []
        self.state_ms: list[float] = []
        self.state_received: dict[int, int] = {}
        """Receipt time [ns] of every arm joint state sample, by its stamp."""
        self.command_received: dict[int, int] = {}
        """Receipt time [ns] of the first command derived from each source stamp."""
        self.solved = threading.Event()
        self.listen(session, keys.cmd_arm_joint_velocity, ArmJointVelocityCommand, self._command)
        self.listen(session, keys.cmd_base_twist, BaseTwistCommand, self._command)
        self.listen(session, keys.ctrl_status, ControllerStatus, self._status)
        self.listen(session, keys.plant_state_arm, ArmJointState, self._plant_state)
        self.listen(session, keys.state_arm_joints, ArmJointState, self._arm_state)

    def _command(self, message: ArmJointVelocityCommand | BaseTwistCommand, received_ns: int) -> None:
        with self.lock:
            if self.recording:
                self.commands.append((message.stamp_ns, message.source_stamp_ns))
                self.command_received.setdefault(message.source_stamp_ns, received_ns)

    def _status(self, message: ControllerStatus, _received_ns: int) -> None:
        if message.window_ids:
            self.solved.set()
        with self.lock:
            if self.recording:
                self.statuses.append((message.source_stamp_ns, message.solve_time_ms, message.trigger_received_ns,
                                      message.step_start_ns))
                self.ticks.append((message.seq, message.deadline_misses))

    def _plant_state(self, message: ArmJointState, received_ns: int) -> None:
        with self.lock:
            if self.recording:
                self.transport_ms.append((received_ns - message.stamp_ns) / NS_PER_MS)

    def _arm_state(self, message: ArmJointState, received_ns: int) -> None:
        with self.lock:
            if self.recording:
                self.state_ms.append((received_ns - message.stamp_ns) / NS_PER_MS)
                self.state_received[message.stamp_ns] = received_ns

    def report(self, duration_s: float, control_rate_hz: float,
               empty_loop: dict[str, Any] | None = None) -> dict[str, Any]:
        """The bench's figures (see the module docstring) and which targets they meet; ``empty_loop`` is the
        same run's empty-loop baseline (:mod:`htmpc_stack.timer_baseline`), the misses' reference."""
        with self.lock:
            timings = plan_timings(self.commands, self.statuses)
            misses = miss_figures(self.ticks)
            transport, state = stats(self.transport_ms), stats(self.state_ms)
            node = node_overheads(timings, self.state_received, self.command_received)
        overhead = stats(t.overhead_ms for t in timings)
        node_overhead = stats(node)
        parts = [p for p in (t.parts_ms() for t in timings) if p is not None]
        own = stats(p[1] + p[2] for p in parts)
        overhead_met = overhead["median"] is not None and overhead["median"] <= OVERHEAD_TARGET_MS
        floor = None if empty_loop is None else empty_loop.get("miss_percent")
        miss_met = misses_within_margin(misses["miss_percent"], floor)
        return {
            "duration_s": duration_s,
            "control_rate_hz": control_rate_hz,
            "plans": len(timings),
            "latency_ms": stats(t.latency_ms for t in timings),
            "solve_ms": stats(t.solve_ms for t in timings),
            "overhead_ms": overhead,
            "node_overhead_ms": node_overhead,
            "overhead_parts_ms": {"to_controller": stats(p[0] for p in parts), "hand_off": stats(p[1] for p in parts),
                                  "in_step": stats(p[2] for p in parts)},
            "controller_own_ms": own,
            "baseline": {"plant_state_one_way_ms": transport, "arm_state_one_way_ms": state},
            "deadline": misses,
            "deadline_baseline": empty_loop,
            "targets": {
                "overhead_median_ms": {"target": f"<= {OVERHEAD_TARGET_MS}", "value": overhead["median"],
                                       "met": overhead_met},
                "node_overhead_median_ms": {
                    "target": f"<= {OVERHEAD_TARGET_MS}", "value": node_overhead["median"],
                    "met": node_overhead["median"] is not None and node_overhead["median"] <= OVERHEAD_TARGET_MS},
                "controller_own_median_ms": {"target": f"<= {OVERHEAD_TARGET_MS}", "value": own["median"],
                                             "met": own["median"] is not None and own["median"] <= OVERHEAD_TARGET_MS},
                "miss_percent": {"target": f"<= empty loop + {MISS_MARGIN_POINTS} points "
                                           f"({'n/a' if floor is None else f'{floor + MISS_MARGIN_POINTS:.2f}'})",
                                 "value": misses["miss_percent"], "met": miss_met},
            },
        }


def bench_settings(control_rate_hz: float) -> dict[str, dict[str, Any]]:
    """The settings the bench gives the controller and the planner: the rate, the :data:`BENCH_MISSION`."""
    return {"htmpc": {"control_rate_hz": control_rate_hz}, "planner": {"mission": BENCH_MISSION}}


def run_bench(duration_s: float, control_rate_hz: float, log_dir: Path, startup_timeout_s: float,
              stop: threading.Event | None = None, *, record: bool = False, profile: Profile | None = None,
              host: str | None = None) -> dict[str, Any]:
    """Start the simulated stack, measure for ``duration_s`` [s] once the controller solves, stop it.

    ``record`` adds the MCAP recorder (:func:`~htmpc_stack.profile_recorder.recording_profile`); its files are listed
    under ``recordings``. ``profile``: run this one (with :func:`bench_settings`) instead of the ``sim`` profile
    on a free loopback port; with ``host``, only that host's share of it (the others' started on their machines:
    :mod:`htmpc_stack.hosts_bench`)."""
    stop = stop or threading.Event()
    with tempfile.TemporaryDirectory(prefix="htmpc-bench-") as tmp:
        if profile is None:
            profile = derive_profile(SIM_PROFILE, Path(tmp) / "bench.yaml", router=loopback_endpoint(free_port()),
                                     settings=bench_settings(control_rate_hz))
        else:
            profile = derive_profile(profile.path, Path(tmp) / "bench.yaml", settings=bench_settings(control_rate_hz))
        profile = recording_profile(profile, record=record)
        supervisor = Supervisor(profile, log_dir, startup_timeout_s=startup_timeout_s, host=host)
        where = profile.router_endpoint(host) + ("" if host is None else f", host {host}")
        _progress(f"starting the stack from {profile.path.name} on {where} (logs in {log_dir})")
        supervisor.start()
        # A session of its own, with the recorder's certificate when security is on (it only listens).
        session = open_session(profile.tool_session(host, role="recorder")) if profile.client_mode else None
        recorder = Recorder(session or supervisor.session, Keys(profile.robot))
        try:
            if not supervisor.run_until(lambda: recorder.solved.is_set() or stop.is_set(), timeout_s=60.0):
                raise RuntimeError(f"the controller solved no task window within 60 s: {supervisor.reports}")
            _progress(f"controller solving; measuring for {duration_s:g} s at {control_rate_hz:g} Hz")
            recorder.start()
            started = time.monotonic()
            baseline = subprocess.Popen(
                [sys.executable, "-m", "htmpc_stack.timer_baseline", "--rate", str(control_rate_hz),
                 "--duration", str(duration_s)], stdout=subprocess.PIPE, text=True)
            next_note = started + 10.0

            def finished() -> bool:
                nonlocal next_note
                now = time.monotonic()
                if now >= next_note:
                    next_note += 10.0
                    _progress(f"  {now - started:5.0f} s / {duration_s:g} s, {len(recorder.statuses)} control ticks")
                return now - started >= duration_s or stop.is_set()

            supervisor.run_until(finished)
            recorder.stop()
            elapsed = time.monotonic() - started
            empty_loop = _baseline_result(baseline)
        finally:
            recorder.close()
            if session is not None:
                session.close()
            supervisor.stop()
        if supervisor.failure is not None:
            raise RuntimeError(f"the stack failed during the bench: {supervisor.failure}")
    result = recorder.report(elapsed, control_rate_hz, empty_loop)
    result["supervisor_reports"] = supervisor.reports
    result["recorder"] = record
    result["recordings"] = [str(path) for path in recording_files(profile, supervisor.run_id)]
    return result


def _baseline_result(process: subprocess.Popen[str]) -> dict[str, Any] | None:
    """The empty loop's figures, once it has finished (None, killed, if it does not within 10 s)."""
    try:
        out, _ = process.communicate(timeout=10.0)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        return None
    try:
        return dict(json.loads(out))
    except (json.JSONDecodeError, TypeError, ValueError):
        return None


def format_report(result: dict[str, Any]) -> str:
    """The figures side by side with the baselines and the targets, for people."""
    def row(name: str, figures: dict[str, Any], note: str = "") -> str:
        median, p99 = figures["median"], figures["p99"]
        cells = "      n/a      n/a" if median is None else f"{median:9.3f}{p99:9.3f}"
        return f"  {name:<38}{cells}{figures['n']:8d}  {note}"

    targets, deadline = result["targets"], result["deadline"]

    def met(name: str) -> str:
        return "met" if targets[name]["met"] else "NOT met"

    lines = [
        f"htmpc-stack bench: {result['duration_s']:.0f} s at control rate {result['control_rate_hz']:g} Hz, "
        f"{result['plans']} plans",
        f"  {'[ms]':<38}{'median':>9}{'p99':>9}{'n':>8}",
        row("latency (state -> command)", result["latency_ms"]),
        row("solve", result["solve_ms"]),
        row("overhead (latency - solve)", result["overhead_ms"],
            f"from the measurement stamp; target median <= {OVERHEAD_TARGET_MS} ms: {met('overhead_median_ms')}"),
        row("node overhead (bus-observed)", result["node_overhead_ms"],
            f"from the state's publication; target median <= {OVERHEAD_TARGET_MS} ms: "
            f"{met('node_overhead_median_ms')}"),
        row("  to the controller", result["overhead_parts_ms"]["to_controller"],
            "source stamp -> the controller's receipt (transport, decoding)"),
        row("  hand-off", result["overhead_parts_ms"]["hand_off"], "receipt -> the control step's start"),
        row("  in the step", result["overhead_parts_ms"]["in_step"],
            "step start -> first command, beyond the solve"),
        row("controller's own (hand-off + in step)", result["controller_own_ms"],
            f"target median <= {OVERHEAD_TARGET_MS} ms: {met('controller_own_median_ms')}"),
        row("baseline: plant state one-way", result["baseline"]["plant_state_one_way_ms"],
            "Zenoh, one hop: plant -> this bench"),
        row("baseline: arm state one-way", result["baseline"]["arm_state_one_way_ms"], "plant -> UR10 driver -> bus"),
    ]
    percent = deadline["miss_percent"]
    lines.append(f"  deadline misses: {deadline['misses']} / {deadline['ticks']} control ticks "
                 f"({'n/a' if percent is None else f'{percent:.2f} %'}); target "
                 f"{targets['miss_percent']['target']} %: {met('miss_percent')}")
    empty = result.get("deadline_baseline")
    if empty is None:
        lines.append("  baseline: empty loop at the control rate: no result")
    else:
        lines.append(f"  baseline: an empty loop at the control rate missed {empty['misses']} / {empty['ticks']} "
                     f"({empty['miss_percent']:.2f} %; wake-up lag median {empty['wake_lag_median_ms']:.2f} ms, "
                     f"p99 {empty['wake_lag_p99_ms']:.1f} ms): the machine's own floor")
    return "\n".join(lines)


def _progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)

