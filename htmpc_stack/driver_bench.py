"""``htmpc-stack bench-driver``: the UR10 driver's ``rtde`` backend beside its ``sim`` backend.

Each backend runs in its own stack, started with the :class:`Supervisor` on a free loopback port with
only the processes the arm needs (no controller, no planner, no base, no mocap):

* ``sim``: the ``sim`` profile: router, simplant, ur10 (``backend: sim``: driver <-> simplant over the bus);
* ``rtde``: the ``hil-arm`` profile: router, simplant, ur_emulator, ur10 (``backend: rtde``: driver ->
  RTDE/URScript -> the UR controller emulator :mod:`emulators.ur.node` -> simplant's arm), on free ports
  instead of the fixed 30004/30002/29999.

The bench plays the controller: it publishes ``cmd/arm/joint_velocity`` every 20 ms (the driver's command
watchdog is 0.2 s), and steps the speed of one joint through +v, 0, -v, 0, ... (one step every hold time,
so the joint returns to where it started every four steps). It measures, per backend:

* command -> motion [ms]: from the first publication of a step's command to the receipt, on the bench's
  subscriber, of the first ``state/arm/joints`` sample whose measured qd on the stepped joint has moved
  from the speed before the step by more than :data:`MOTION_FRACTION` of the step, in the step's
  direction (:func:`step_responses`); "measured" is the same to that sample's stamp (its measurement time,
  without its delivery); a step with no such sample before the next step counts as missed;
* reading -> bus [ms]: receipt of each ``state/arm/joints`` sample minus its stamp (sim: the plant's stamp;
  rtde: the controller's timestamp mapped onto the stack clock by the driver);
* baseline in the same run: the one-way delay (receipt minus stamp) of the plant's raw ``plant/state/arm``.

Median, p99 and count per backend side by side, and the ratio rtde/sim.

Then the Ridgeback's ``can`` backend on its bus (:mod:`htmpc_stack.bus_load`): frames/s by kind and the bus load
against each firmware of the emulator, beside Clearpath's own driver's rate.
"""

from __future__ import annotations

import bisect
import math
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from htmpc_stack.bench import NS_PER_MS, BusListener, _progress, free_port, stats
from htmpc_stack.bus_load import format_bus_report, run_bus_bench
from htmpc_stack.keys import Keys
from htmpc_stack.messages import ArmJointState, ArmJointVelocityCommand
from htmpc_stack.profile import Profile, derive_profile, load_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.supervisor import Supervisor
from htmpc_stack.zconfig import loopback_endpoint
from mm_description.limits import ARM_JOINT_LIMITS

BACKENDS = ("sim", "rtde")
BACKEND_PROFILES = {"sim": packaged_profile("sim"), "rtde": packaged_profile("hil-arm")}
KEEP = {"sim": ("router", "simplant", "ur10"), "rtde": ("router", "simplant", "ur_emulator", "ur10")}
"""The processes each backend's stack runs; the profile's others are dropped."""
EMULATOR = "ur_emulator"
"""The controller's emulator: in a stack that runs it, it and the driver's backend section get free ports."""

JOINT = 5
"""The stepped joint: wrist 3 (light, mid-range at home, far from its bounds)."""
SPEED_RAD_S = 0.2
"""Step size [rad/s]: well within the joint's 3 rad/s; over a 1 s hold the joint moves 0.2 rad."""
assert 0 < SPEED_RAD_S < ARM_JOINT_LIMITS.max_velocity[JOINT]
HOLD_S = 1.0
"""Default time between steps [s]: the driver's limiter ramps 0.2 rad/s in about 60 ms, the plant settles."""
MIN_HOLD_S = 0.3
"""Shortest hold (``--steps`` over ``--duration``) [s]."""
COMMAND_PERIOD_S = 0.02
"""The bench publishes a command this often (50 Hz), as a controller would."""
MOTION_FRACTION = 0.1
"""A sample shows a step's motion once its qd has moved this share of the step, in its direction."""
READY_TIMEOUT_S = 60.0
"""Time for the first step to show on the joint (the rtde driver first sends and starts its program) [s]."""


# ------------------------------------------------------------------------------------------------
# The measurement maths: pure functions on what the bench recorded.

@dataclass(frozen=True)
class Step:
    """A commanded speed step on the stepped joint: its first command's publication [ns, bench clock] and
    the commanded speed before and after it [rad/s]."""

    published_ns: int
    before: float
    after: float


@dataclass(frozen=True)
class BenchedJointSample:
    """A ``state/arm/joints`` sample as the bench saw it: receipt [ns], stamp [ns], qd of the stepped joint."""

    received_ns: int
    stamp_ns: int
    qd: float


@dataclass(frozen=True)
class StepResponse:
    """A step and the first sample that shows its motion (None: missed)."""

    step: Step
    sample: BenchedJointSample | None

    @property
    def latency_ms(self) -> float | None:
        """Command publication -> receipt of the first moving sample [ms]."""
        return None if self.sample is None else (self.sample.received_ns - self.step.published_ns) / NS_PER_MS

    @property
    def measured_ms(self) -> float | None:
        """Command publication -> stamp of the first moving sample [ms] (without its delivery)."""
        return None if self.sample is None else (self.sample.stamp_ns - self.step.published_ns) / NS_PER_MS


def step_levels(n: int, speed: float) -> list[float]:
    """The commanded speeds of ``n`` steps from rest: +speed, 0, -speed, 0, ... (the joint returns every 4)."""
    cycle = (speed, 0.0, -speed, 0.0)
    return [cycle[i % 4] for i in range(n)]


def shows_motion(qd: float, step: Step, fraction: float = MOTION_FRACTION) -> bool:
    """Whether ``qd`` has moved from the speed before ``step`` by more than ``fraction`` of it, its way."""
    delta = step.after - step.before
    if delta == 0.0:
        raise ValueError(f"a step from {step.before} to {step.after} rad/s is no step")
    return (qd - step.before) * math.copysign(1.0, delta) > fraction * abs(delta)


def step_responses(steps: Iterable[Step], samples: Iterable[BenchedJointSample],
                   fraction: float = MOTION_FRACTION) -> list[StepResponse]:
    """Match each step to the first sample received after its publication (and before the next step's)
    that shows its motion (:func:`shows_motion`); samples are taken in receipt order. Sorted by step."""
    ordered_steps = sorted(steps, key=lambda s: s.published_ns)
    ordered = sorted(samples, key=lambda s: s.received_ns)
    receipts = [s.received_ns for s in ordered]
    out = []
    for i, step in enumerate(ordered_steps):
        end = ordered_steps[i + 1].published_ns if i + 1 < len(ordered_steps) else None
        first = None
        for sample in ordered[bisect.bisect_right(receipts, step.published_ns):]:
            if end is not None and sample.received_ns >= end:
                break
            if shows_motion(sample.qd, step, fraction):
                first = sample
                break
        out.append(StepResponse(step, first))
    return out


def backend_figures(steps: Sequence[Step], samples: Sequence[BenchedJointSample], state_ms: Iterable[float],
                    plant_ms: Iterable[float], fraction: float = MOTION_FRACTION) -> dict[str, Any]:
    """One backend's figures: command -> motion (receipt and stamp), missed steps, reading -> bus, baseline."""
    responses = step_responses(steps, samples, fraction)
    matched = [r for r in responses if r.sample is not None]
    return {
        "steps": len(responses),
        "missed_steps": len(responses) - len(matched),
        "command_to_motion_ms": stats(r.latency_ms for r in matched if r.latency_ms is not None),
        "command_to_motion_measured_ms": stats(r.measured_ms for r in matched if r.measured_ms is not None),
        "reading_to_bus_ms": stats(state_ms),
        "baseline_plant_state_one_way_ms": stats(plant_ms),
    }


FIGURES = ("command_to_motion_ms", "command_to_motion_measured_ms", "reading_to_bus_ms",
           "baseline_plant_state_one_way_ms")


def ratio(numerator: float | int | None, denominator: float | int | None) -> float | None:
    """``numerator / denominator``, None if either is missing or the denominator is not positive."""
    if numerator is None or denominator is None or denominator <= 0:
        return None
    return float(numerator) / float(denominator)


def ratios(rtde: dict[str, Any], sim: dict[str, Any]) -> dict[str, dict[str, float | None]]:
    """rtde / sim of the median and the p99 of each figure."""
    return {name: {k: ratio(rtde[name][k], sim[name][k]) for k in ("median", "p99")} for name in FIGURES}


# ------------------------------------------------------------------------------------------------
# On the bus.

class StepRecorder(BusListener):
    """Records ``state/arm/joints`` (the stepped joint's qd, receipt, stamp) and the one-way delays of it and of
    ``plant/state/arm`` once started; :attr:`moving` is set by the first sample showing a step's motion at all."""

    def __init__(self, session: zenoh.Session, keys: Keys, joint: int, speed: float) -> None:
        super().__init__()
        self.samples: list[BenchedJointSample] = []
        self.state_ms: list[float] = []
        self.plant_ms: list[float] = []
        self.seen = threading.Event()
        """Set by the first ``state/arm/joints`` sample."""
        self.moving = threading.Event()
        self._joint, self._threshold = joint, MOTION_FRACTION * speed
        self.listen(session, keys.state_arm_joints, ArmJointState, self._on_state)
        self.listen(session, keys.plant_state_arm, ArmJointState, self._on_plant)

    def _on_state(self, message: ArmJointState, received_ns: int) -> None:
        qd = message.qd[self._joint]
        self.seen.set()
        if abs(qd) > self._threshold:
            self.moving.set()
        with self.lock:
            if self.recording:
                self.samples.append(BenchedJointSample(received_ns, message.stamp_ns, qd))
                self.state_ms.append((received_ns - message.stamp_ns) / NS_PER_MS)

    def _on_plant(self, message: ArmJointState, received_ns: int) -> None:
        with self.lock:
            if self.recording:
                self.plant_ms.append((received_ns - message.stamp_ns) / NS_PER_MS)

    def figures(self, steps: Sequence[Step]) -> dict[str, Any]:
        with self.lock:
            samples, state_ms, plant_ms = list(self.samples), list(self.state_ms), list(self.plant_ms)
        return backend_figures(steps, samples, state_ms, plant_ms)


class Commander:
    """Plays the controller on ``cmd/arm/joint_velocity``: a command every :data:`COMMAND_PERIOD_S`, zero until
    :meth:`begin`, then a step through :func:`step_levels` every ``hold_s``; the steps published once
    :attr:`measuring` is set are kept in :attr:`steps`. On its own thread."""

    def __init__(self, session: zenoh.Session, keys: Keys, joint: int, speed: float, hold_s: float) -> None:
        self._publisher = session.declare_publisher(keys.cmd_arm_joint_velocity, express=True)  # type: ignore[call-arg]
        self._joint, self._speed, self._hold_s = joint, speed, hold_s
        self.steps: list[Step] = []
        self.measuring = threading.Event()
        self._begin = threading.Event()
        self._stop = threading.Event()
        self._seq = 0
        self._thread = threading.Thread(target=self._run, name="bench-commander", daemon=True)
        self._thread.start()

    def begin(self) -> None:
        """Start stepping."""
        self._begin.set()

    def measured_steps(self) -> int:
        return len(self.steps)

    def _publish(self, speed: float) -> int:
        qd = [0.0] * 6
        qd[self._joint] = speed
        published_ns = time.time_ns()
        self._publisher.put(ArmJointVelocityCommand(stamp_ns=published_ns, seq=self._seq, qd=tuple(qd)).encode())
        self._seq += 1
        return published_ns

    def _run(self) -> None:
        level, index = 0.0, 0
        next_command = time.monotonic()
        next_step: float | None = None
        cycle = step_levels(4, self._speed)
        while not self._stop.is_set():
            now = time.monotonic()
            if next_step is None and self._begin.is_set():
                next_step = now
            if next_step is not None and now >= next_step:
                before, level = level, cycle[index % 4]
                index += 1
                published_ns = self._publish(level)
                if self.measuring.is_set():
                    self.steps.append(Step(published_ns, before, level))
                next_step += self._hold_s
                next_command = now + COMMAND_PERIOD_S
            elif now >= next_command:
                self._publish(level)
                next_command += COMMAND_PERIOD_S
                if next_command < now:  # a stall: do not burst to catch up
                    next_command = now + COMMAND_PERIOD_S
            wake = next_command if next_step is None else min(next_command, next_step)
            self._stop.wait(max(0.0, wake - time.monotonic()))
        self._publish(0.0)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._publisher.undeclare()


def backend_profile(backend: str, target: Path) -> Profile:
    """The backend's profile on a free router port, only the arm's processes, the RTDE ports free ones."""
    source = BACKEND_PROFILES[backend]
    names = load_profile(source).processes
    settings: dict[str, dict[str, Any]] = {}
    if EMULATOR in KEEP[backend]:
        ports = {"rtde_port": free_port(), "secondary_port": free_port(), "dashboard_port": free_port()}
        section = names["ur10"].settings["backend"]  # the driver's backend section, named after it
        settings = {EMULATOR: ports, "ur10": {section: ports}}
    return derive_profile(source, target, router=loopback_endpoint(free_port()), settings=settings,
                          drop=tuple(n for n in names if n not in KEEP[backend]))


def run_backend(backend: str, duration_s: float, steps: int, log_dir: Path, startup_timeout_s: float,
                stop: threading.Event) -> dict[str, Any]:
    """Start the backend's stack, step the joint ``steps`` times over ``duration_s`` [s] once it moves, stop it."""
    hold_s = duration_s / steps
    with tempfile.TemporaryDirectory(prefix="htmpc-bench-driver-") as tmp:
        profile = backend_profile(backend, Path(tmp) / f"bench-driver-{backend}.yaml")
        supervisor = Supervisor(profile, log_dir / backend, startup_timeout_s=startup_timeout_s)
        _progress(f"{backend}: starting {', '.join(n for g in profile.groups for n in g)} from "
                  f"{BACKEND_PROFILES[backend].name} on {profile.router} (logs in {log_dir / backend})")
        supervisor.start()
        keys = Keys(profile.robot)
        recorder = StepRecorder(supervisor.session, keys, JOINT, SPEED_RAD_S)
        commander = Commander(supervisor.session, keys, JOINT, SPEED_RAD_S, hold_s)
        try:
            _wait(supervisor, lambda: recorder.seen.is_set() or stop.is_set(), READY_TIMEOUT_S,
                  f"{backend}: no state/arm/joints within {READY_TIMEOUT_S:g} s")
            commander.begin()
            _wait(supervisor, lambda: recorder.moving.is_set() or stop.is_set(), READY_TIMEOUT_S,
                  f"{backend}: the joint did not move within {READY_TIMEOUT_S:g} s of the first step")
            _progress(f"{backend}: the joint moves; measuring {steps} steps of {SPEED_RAD_S:g} rad/s on joint "
                      f"{JOINT}, one every {hold_s:.2f} s ({duration_s:g} s)")
            recorder.start()
            commander.measuring.set()
            started = time.monotonic()
            next_note = started + 10.0

            def finished() -> bool:
                nonlocal next_note
                now = time.monotonic()
                if now >= next_note:
                    next_note += 10.0
                    _progress(f"  {backend}: {now - started:5.0f} s / {duration_s:g} s, "
                              f"{commander.measured_steps()} steps")
                # the last step's hold passes before stopping, so that its response can be seen
                return (commander.measured_steps() >= steps and now - started >= steps * hold_s) or stop.is_set()

            supervisor.run_until(finished)
            commander.measuring.clear()
            recorder.stop()
            elapsed = time.monotonic() - started
        finally:
            commander.close()
            recorder.close()
            supervisor.stop()
        if supervisor.failure is not None:
            raise RuntimeError(f"{backend}: the stack failed during the bench: {supervisor.failure}")
    result = recorder.figures(commander.steps[:steps])
    result.update(duration_s=elapsed, hold_s=hold_s, supervisor_reports=supervisor.reports)
    return result


def _wait(supervisor: Supervisor, predicate: Callable[[], bool], timeout_s: float, message: str) -> None:
    if not supervisor.run_until(predicate, timeout_s=timeout_s):
        raise RuntimeError(f"{message}: {supervisor.failure or supervisor.reports}")


def run_driver_bench(duration_s: float, steps: int | None, log_dir: Path, startup_timeout_s: float,
                     stop: threading.Event | None = None, backends: Sequence[str] = BACKENDS,
                     ridgeback: bool = True) -> dict[str, Any]:
    """Each backend in turn for ``duration_s`` [s] with ``steps`` steps (default: one per :data:`HOLD_S`), then
    (``ridgeback``) the Ridgeback's bus for ``duration_s`` per firmware."""
    stop = stop or threading.Event()
    steps = steps if steps is not None else max(1, round(duration_s / HOLD_S))
    if duration_s / steps < MIN_HOLD_S:
        raise ValueError(f"{steps} steps in {duration_s:g} s hold each {duration_s / steps:.2f} s; "
                         f"at least {MIN_HOLD_S} s is needed for the joint to settle")
    result: dict[str, Any] = {"joint": JOINT, "speed_rad_s": SPEED_RAD_S, "motion_fraction": MOTION_FRACTION,
                              "command_period_s": COMMAND_PERIOD_S, "steps_per_backend": steps, "backends": {}}
    for backend in backends:
        if stop.is_set():
            break
        result["backends"][backend] = run_backend(backend, duration_s, steps, log_dir, startup_timeout_s, stop)
    measured = result["backends"]
    result["ratio_rtde_sim"] = ratios(measured["rtde"], measured["sim"]) if {"rtde", "sim"} <= set(measured) else None
    if ridgeback and not stop.is_set():
        result["ridgeback"] = run_bus_bench(duration_s, log_dir, startup_timeout_s, stop)
    return result


LABELS = {
    "command_to_motion_ms": "command -> motion (bus)",
    "command_to_motion_measured_ms": "command -> motion (stamp)",
    "reading_to_bus_ms": "reading -> bus",
    "baseline_plant_state_one_way_ms": "baseline: plant state one-way",
}


def format_report(result: dict[str, Any]) -> str:
    """The backends side by side and the ratio rtde/sim, for people."""
    backends = result["backends"]
    names = list(backends)

    def cells(figures: dict[str, Any]) -> str:
        if figures["median"] is None:
            return f"{'n/a':>9}{'n/a':>9}{figures['n']:7d}"
        return f"{figures['median']:9.2f}{figures['p99']:9.2f}{figures['n']:7d}"

    def ratio_cells(name: str) -> str:
        r = (result.get("ratio_rtde_sim") or {}).get(name)
        if r is None:
            return ""
        return "  " + "".join(f"{'n/a' if r[k] is None else f'{r[k]:.2f}':>8}" for k in ("median", "p99"))

    lines = [f"htmpc-stack bench-driver: {result['steps_per_backend']} steps of {result['speed_rad_s']:g} rad/s "
             f"on arm joint {result['joint']} per backend (+v, 0, -v, 0, ...), commands every "
             f"{1e3 * result['command_period_s']:.0f} ms; motion = qd past {100 * result['motion_fraction']:.0f} % "
             "of the step"]
    head = "".join(f"{n + ' median':>13}{'p99':>9}{'n':>7}" for n in names)
    show_ratio = result.get("ratio_rtde_sim") is not None
    lines.append(f"  {'[ms]':<31}{head}" + (f"  {'rtde/sim':>8}{'p99':>8}" if show_ratio else ""))
    for name in FIGURES:
        lines.append(f"  {LABELS[name]:<31}" + "".join(f"    {cells(backends[n][name])}" for n in names)
                     + ratio_cells(name))
    for n in names:
        b = backends[n]
        lines.append(f"  {n}: {b['steps']} steps, {b['missed_steps']} missed, {b['duration_s']:.0f} s")
        lines.extend(f"  {n} supervisor: {line}" for line in b["supervisor_reports"])
    lines.append("  command -> motion: first publication of a step's command -> receipt (bus) or stamp of the first "
                 "state/arm/joints sample showing it; reading -> bus: receipt - stamp of state/arm/joints")
    if result.get("ridgeback"):
        lines.extend(format_bus_report(result["ridgeback"]))
    return "\n".join(lines)

