"""The stack across three machines: network namespaces of a :class:`~htmpc_stack.netns.Lab` (robot, compute,
operator on one switch), each running its share of ``profiles/hil-hosts.yaml`` as a user would
(``htmpc-stack up --host robot``, ``up --host compute``, ``demo --host operator``).

The split: simplant, the UR and Ridgeback emulators and the two drivers on the robot (the drivers next to their
devices, their watchdogs local); the controller, the planner and the recorder on the compute workstation; the
Motive emulator, the motion-capture bridge and the operator's CLI on the operator's machine (the motion-capture
PC). Faults across the machines are asserted on the plant's own state, tapped on the robot (``tests/bus_tap.py``):

* the robot's cable pulled mid-mission: the robot stops within the drivers' watchdog and its stop ramp; the
  cable back in does not move it (the drivers hold, ``after_command_loss: hold``) until the operator's
  ``htmpc-stack plan resume``; then the mission completes 6/6, its summary naming what happened;
* the compute link through a relay adding 50 ms each way and short stalls: the mission goes on, and the demo's
  summary reports the state delay the controller saw, its deadline misses and the tracking errors; then the compute
  router killed: the robot stops (the drivers hold), the compute supervisor restarts the router, its clients
  reconnect, the robot stays held until the operator resumes; the mission completes.

Few stack runs (each costs about a minute of the machine), each combining its scenarios. Where ``ip netns`` or
root is missing the tests are skipped with the reason; under ``CI`` they fail instead.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from delay_relay import Schedule
from hostile_session import FORGED_SEQ
from lab_stack import PYTHON, TESTS, LabStack, lab_or_skip, largest, moving, still_since, wait_for

from drivers.config import DriverConfig
from htmpc_stack.messages import HOLD_PREFIX
from htmpc_stack.profile import Profile, derive_profile
from htmpc_stack.profiles import packaged_profile
from mm_description.limits import ARM_JOINT_LIMITS, BASE_TWIST_LIMITS

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

HIL_HOSTS = packaged_profile("hil-hosts")
ROBOT_KEYS = ("plant/state/base", "plant/state/arm", "cmd/arm/joint_velocity", "cmd/base/twist", "status/ur10",
              "status/ridgeback", "plan/progress")
AT_REST = 0.01
"""Below this every plant speed counts as rest [m/s, rad/s]: the contact solver's residue, far from any motion."""
MOVING = 0.05
"""Above this the robot is moving [m/s, rad/s]."""
STOP_SLACK_S = 1.0
"""Scheduling slack on the stop bound: on this shared 2-core machine processes stall for tens to hundreds of ms."""


def watchdog_s(profile: Profile, driver: str) -> float:
    default = next(f.default for f in dataclasses.fields(DriverConfig) if f.name == "watchdog_s")
    return float(profile.process(driver).settings.get("watchdog_s", default))  # type: ignore[arg-type]


def stop_bound_s(profile: Profile, before_cut: list[dict[str, Any]]) -> float:
    """The longest the robot may take to rest after its commands stop: the drivers' watchdog, then their stop
    ramp within the acceleration bounds from the fastest motion seen just before, plus :data:`STOP_SLACK_S`."""
    import numpy as np  # noqa: PLC0415

    base = [r["msg"] for r in before_cut if "vx" in r["msg"]]
    arm = [r["msg"] for r in before_cut if "qd" in r["msg"]]
    ramp = max([BASE_TWIST_LIMITS.stop_time_s(np.array([m["vx"], m["vy"], m["wz"]])) for m in base]
               + [ARM_JOINT_LIMITS.stop_time_s(np.array(m["qd"])) for m in arm] + [0.0])
    return max(watchdog_s(profile, "ur10"), watchdog_s(profile, "ridgeback")) + ramp + STOP_SLACK_S


def plant(tap: Any, since_ns: int = 0) -> list[dict[str, Any]]:
    return tap.records("plant/state/base", since_ns) + tap.records("plant/state/arm", since_ns)


def progress_at(tap: Any, task: int) -> bool:
    records = tap.records("plan/progress")
    return bool(records) and records[-1]["msg"]["l_o"] >= task


def assert_stops_and_holds(stack: LabStack, tap: Any, fault_ns: int, ready: Any) -> int:
    """After a fault at ``fault_ns`` that stops the controller's commands: the plant at rest within the stop bound;
    once ``ready()`` (the fault over) and the controller's commands reach the robot again, the plant still at rest
    and the drivers degraded (their hold). Returns when the drivers are seen holding."""
    before = plant(tap, fault_ns - 500_000_000)
    before = [r for r in before if r["t_ns"] < fault_ns]
    assert moving(before, MOVING), "the robot was not moving when the fault came"
    bound = stop_bound_s(stack.profile, before)
    wait_for(lambda: all(still_since(tap.records(k, fault_ns), AT_REST) is not None
                         for k in ("plant/state/base", "plant/state/arm")),
             "the plant at rest after the fault", 30.0)
    rested = max(still_since(tap.records(k, fault_ns), AT_REST) or 0 for k in ("plant/state/base", "plant/state/arm"))
    took = (rested - fault_ns) / 1e9
    assert took <= bound, f"the robot took {took:.2f} s to rest (bound {bound:.2f} s: watchdog + stop ramp + slack)"
    wait_for(ready, "the end of the fault", 60.0)
    back = time.time_ns()

    def commanded() -> bool:  # a second of the controller's commands (100 Hz) reach the drivers again; they are
        # zero: the controller follows the drivers' status and brakes while they hold (without the hold, the drivers
        # follow the stream again, report ok, and the controller drives on)
        return all(len(tap.records(key, back)) >= 100 for key in ("cmd/base/twist", "cmd/arm/joint_velocity"))

    wait_for(commanded, "the controller's commands reaching the robot again", 90.0)
    held = plant(tap, back)
    assert not moving(held, AT_REST), (f"the robot moved ({largest(held):.3f}) when its commands came back, before "
                                       "the operator resumed")
    statuses = [r["msg"] for k in ("status/ur10", "status/ridgeback") for r in tap.records(k, back)]
    assert {s["node"] for s in statuses if s["state"] == "degraded"} == {"ur10", "ridgeback"}, statuses[-4:]
    return back


def resume_and_finish(stack: LabStack, tap: Any, demo: Any) -> dict[str, Any]:
    resumed = time.time_ns()
    result = stack.cli("operator", "plan", "resume")
    assert result.returncode == 0, result.stdout + result.stderr
    wait_for(lambda: moving(plant(tap, resumed), MOVING), "the robot moving after the operator's resume", 60.0)
    status = stack.wait_exit(demo, 400.0)
    summary = stack.summary()
    assert status == 0, stack.output("demo-operator")[-3000:]
    assert summary["finished"] and summary["tasks_done"] == summary["tasks_total"] == 6, summary
    return summary


def test_the_delivery_across_three_hosts_stops_when_the_robot_is_cut_off_and_holds_until_resumed(
        tmp_path: Path) -> None:
    lab = lab_or_skip()
    profile = derive_profile(HIL_HOSTS, tmp_path / "hil-hosts.yaml")
    stack = LabStack(lab, profile, tmp_path)
    try:
        stack.up("robot")
        stack.up("compute")
        demo = stack.demo("operator", "--timeout", "400")
        tap = stack.tap("robot", "robot", ROBOT_KEYS)
        wait_for(lambda: progress_at(tap, 2) and moving(plant(tap, time.time_ns() - 300_000_000), MOVING),
                 "the mission on its second leg, the robot moving", 300.0,
                 failed=lambda: demo.poll() is not None and stack.output("demo-operator"))
        cut = time.time_ns()
        lab.cut("robot")

        def parted() -> bool:  # the robot's supervisor sees the compute host's processes go (the lease ran out)
            return "htmpc (host compute) lost its liveliness token" in stack.output("up-robot")

        def restored() -> bool:
            if parted():
                lab.restore("robot")
                return True
            return False

        assert_stops_and_holds(stack, tap, cut, restored)
        summary = resume_and_finish(stack, tap, demo)
        reports = summary["supervisor_reports"]
        assert any("(host robot) lost its liveliness token" in r for r in reports), reports
        faults = ("ur10 reports a device fault", "ridgeback reports a device fault")
        assert any(r.startswith(faults) for r in reports), reports
        assert list((tmp_path / "recordings").glob("*.mcap")), "the recorder on the compute host wrote nothing"
    finally:
        stack.close()
        lab.close()


def test_a_slow_stalling_compute_link_is_reported_and_a_compute_router_restart_holds_the_robot_until_resumed(
        tmp_path: Path) -> None:
    lab = lab_or_skip()
    raw = yaml.safe_load(HIL_HOSTS.read_text())
    relay = "tcp/127.0.0.1:7450"  # on the compute machine's loopback, forwarding to the robot's router
    raw["hosts"]["compute"]["connect"] = [{"host": "robot", "via": relay}]
    profile = derive_profile(HIL_HOSTS, tmp_path / "hil-hosts.yaml", hosts=raw["hosts"])
    stack = LabStack(lab, profile, tmp_path)
    try:
        stack.start("compute", "relay", [PYTHON, str(TESTS / "delay_relay.py"), "--listen", "127.0.0.1:7450",
                                         "--target", f"{lab.address('robot')}:7447", "--delay-ms", "50",
                                         "--stall-ms", "80", "--stall-every-s", "3"])
        wait_for(lambda: "listening" in stack.output("relay"), "the relay", 30.0)
        stack.up("robot")
        stack.up("compute", "--no-record")
        demo = stack.demo("operator", "--timeout", "400")
        tap = stack.tap("robot", "robot", ROBOT_KEYS)
        wait_for(lambda: progress_at(tap, 3) and moving(plant(tap, time.time_ns() - 300_000_000), MOVING),
                 "the mission half done over the slow link, the robot moving", 300.0,
                 failed=lambda: demo.poll() is not None and stack.output("demo-operator"))
        killed = time.time_ns()
        os.kill(stack.pid_of("compute", "router_compute"), signal.SIGKILL)

        def restarted() -> bool:
            return "router_compute exited with code -9; restart 1/" in stack.output("up-compute")

        assert_stops_and_holds(stack, tap, killed, restarted)
        summary = resume_and_finish(stack, tap, demo)
        delay = summary["state_delay_ms"]
        assert delay["n"] > 100 and delay["median"] >= 50.0, delay  # the relay's 50 ms, as the controller saw it
        assert "control_thread" in summary["deadline_misses"]["htmpc"], summary["deadline_misses"]
        assert len(summary["tasks"]) == 6 and set(summary["task_errors_m"]) == set(summary["tasks"])  # tracking
    finally:
        stack.close()
        lab.close()
    relayed = stack.output("relay").strip().splitlines()[-1]
    assert '"stalls": ' in relayed and '"stalls": 0' not in relayed, relayed


def test_the_relay_delays_every_chunk_and_stalls_at_the_end_of_each_period() -> None:
    schedule = Schedule(delay_s=0.05, stall_s=0.1, every_s=1.0, t0=100.0)
    assert schedule.release_at(100.0) == pytest.approx(100.05)
    assert schedule.release_at(100.84) == pytest.approx(100.89)  # due before the stall: delayed only
    assert schedule.release_at(100.86) == pytest.approx(101.0)  # due within it: after it
    assert schedule.release_at(101.2) == pytest.approx(101.25)
    assert schedule.stalls_seen == {0}
    assert Schedule(delay_s=0.05).release_at(7.0) == pytest.approx(7.05)  # no stalls configured


HOSTILE_KEYS = ("cmd/arm/joint_velocity", "cmd/base/twist", "state/base/pose", "mocap/bodies/person_2", "plan/tasks")
"""What a wrong role tries: command the arm and the base, forge a state and a mocap sample, publish a plan."""


def hostile(stack: LabStack, name: str, endpoint: str, *credentials: str, put: tuple[str, ...] = ()) -> Any:
    """``tests/hostile_session.py`` on the operator's machine (started; its result: :func:`verdict`)."""
    argv = [PYTHON, str(TESTS / "hostile_session.py"), "--endpoint", endpoint, "--declared",
            stack.lab.address("robot"), "--duration", "3", *credentials]
    for key in put:
        argv += ["--put", key]
    return stack.start("operator", f"hostile-{name}", argv)


def verdict(stack: LabStack, name: str, process: Any) -> dict[str, Any]:
    assert stack.wait_exit(process, 60.0) == 0, stack.output(f"hostile-{name}")
    return dict(json.loads(stack.output(f"hostile-{name}").strip().splitlines()[-1]))


def test_with_tls_and_access_control_no_wrong_credential_moves_the_robot_and_the_mission_completes(
        tmp_path: Path) -> None:
    from htmpc_stack.security.certs import make_certs  # noqa: PLC0415  (cryptography)

    lab = lab_or_skip()
    routers = {"robot": [lab.address("robot")], "compute": ["127.0.0.1"], "operator": ["127.0.0.1"]}
    certs, foreign = tmp_path / "certs", tmp_path / "foreign"
    make_certs(certs, routers)
    make_certs(foreign, routers)  # another CA: valid-looking certificates the bus never issued
    profile = derive_profile(HIL_HOSTS, tmp_path / "hil-hosts-tls.yaml", tls_certs=certs)
    stack = LabStack(lab, profile, tmp_path)
    robot_lan, operator_local = f"tls/{lab.address('robot')}:7447", "tls/127.0.0.1:7447"
    try:
        stack.up("robot")
        stack.up("compute", "--no-record")
        demo = stack.demo("operator", "--timeout", "400")
        tap = stack.tap("robot", "robot", (*ROBOT_KEYS, "state/base/pose", "mocap/bodies/*", "plan/tasks",
                                           "status/htmpc"))
        wait_for(lambda: progress_at(tap, 1) and moving(plant(tap, time.time_ns() - 300_000_000), MOVING),
                 "the mission under way over TLS, the robot moving", 300.0,
                 failed=lambda: demo.poll() is not None and stack.output("demo-operator"))
        paused = stack.cli("operator", "plan", "pause")  # an operator's command, allowed, across the machines
        assert paused.returncode == 0, paused.stdout + paused.stderr
        wait_for(lambda: (still := [still_since(tap.records(k), AT_REST) for k in ("plant/state/base",
                                                                                  "plant/state/arm")])
                 and None not in still and time.time_ns() - max(s or 0 for s in still) > 1e9,
                 "the robot at rest for a second after the pause", 60.0)
        attack = time.time_ns()
        ca = ("--ca", str(certs / "ca.pem"))
        refused = {
            # no certificate: TLS with the CA alone, and plain TCP, to the robot's router and to the laptop's own
            "no-cert-robot": hostile(stack, "no-cert-robot", robot_lan, *ca, put=HOSTILE_KEYS),
            "no-cert-local": hostile(stack, "no-cert-local", operator_local, *ca, put=HOSTILE_KEYS),
            "tcp-robot": hostile(stack, "tcp-robot", f"tcp/{lab.address('robot')}:7447", put=HOSTILE_KEYS),
            # a certificate of another CA, with the name of a role that may command (the controller's)
            "foreign-ca": hostile(stack, "foreign-ca", robot_lan, *ca, "--cert", str(foreign / "controller.pem"),
                                  "--key", str(foreign / "controller.key"), put=HOSTILE_KEYS),
        }
        admitted = {  # valid certificates of roles that may not command, forge a state or a mocap sample, or plan
            f"{role}-{where}": hostile(stack, f"{role}-{where}", endpoint, *ca, "--cert", str(certs / f"{role}.pem"),
                                       "--key", str(certs / f"{role}.key"), put=HOSTILE_KEYS)
            for role in ("operator", "recorder") for where, endpoint in (("robot", robot_lan),
                                                                           ("local", operator_local))}
        for name, process in refused.items():
            result = verdict(stack, name, process)
            assert not result["connected"], f"{name}: a session without a valid certificate connected: {result}"
        for name, process in admitted.items():
            result = verdict(stack, name, process)
            assert result["connected"] and all(n > 100 for n in result["sent"].values()), (name, result)
        over = time.time_ns()
        forged = [r for r in tap.records(since_ns=attack) if isinstance(r["msg"], dict)
                  and r["msg"].get("seq", 0) >= FORGED_SEQ]
        assert not forged, f"forged messages reached the robot's machine: {forged[:3]}"
        during = plant(tap, attack)
        assert not moving(during, AT_REST), f"the robot moved during the attacks ({largest(during):.4f})"
        holds = [r["msg"] for r in tap.records(since_ns=attack) if r["key"].startswith("status/")
                 and (r["msg"].get("detail") or "").startswith(HOLD_PREFIX)]
        assert not holds, f"an intruder got as far as a node (it holds): {holds[:2]}"  # the routers stopped them
        assert over > attack
        summary = resume_and_finish(stack, tap, demo)
        assert not [r for r in summary["supervisor_reports"] if "device fault" in r], summary["supervisor_reports"]
    finally:
        stack.close()
        lab.close()


def test_without_namespaces_the_tests_skip_with_the_reason_but_fail_under_ci(monkeypatch: pytest.MonkeyPatch) -> None:
    import lab_stack  # noqa: PLC0415

    monkeypatch.setattr(lab_stack.netns, "unavailable", lambda: "network namespaces need root (ip netns add)")
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="network namespaces unavailable: .*need root"):
        lab_or_skip()
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI is set but the network-namespace tests cannot run"):
        lab_or_skip()


def test_the_lab_keeps_its_addresses_inside_its_namespaces_and_leaves_nothing_behind() -> None:
    import subprocess  # noqa: PLC0415

    from htmpc_stack import netns  # noqa: PLC0415

    lab = lab_or_skip()
    try:
        inside = lab.run("compute", ["ip", "-4", "addr", "show", "eth0"], capture_output=True, text=True).stdout
        assert f"inet {lab.address('compute')}/24" in inside
        outside = subprocess.run(["ip", "-4", "addr"], capture_output=True, text=True, check=True).stdout
        assert str(netns.SUBNET.network_address)[:-1] not in outside  # the machine's own namespace has none of it
        six = lab.run("robot", ["sysctl", "-n", "net.ipv6.conf.eth0.disable_ipv6"], capture_output=True, text=True)
        assert six.stdout.strip() == "1"  # no IPv6: no router solicitations, no multicast listener reports
        probe = [PYTHON, "-c", "import socket, sys; socket.create_connection((sys.argv[1], 9), timeout=2)"]
        refused = lab.run("operator", [*probe, lab.address("robot")], capture_output=True, text=True)
        assert "ConnectionRefusedError" in refused.stderr  # the robot answers (nothing listens on port 9)
        lab.cut("robot")
        cut = lab.run("operator", [*probe, lab.address("robot")], capture_output=True, text=True)
        assert "TimeoutError" in cut.stderr or "timed out" in cut.stderr  # the cable is out: no answer at all
        lab.restore("robot")
    finally:
        lab.close()
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=True).stdout
    assert not any(name in listed for name in (*lab.namespaces.values(), lab.switch))


def test_a_dead_runs_namespaces_are_removed_by_the_next_lab() -> None:
    import subprocess  # noqa: PLC0415

    from htmpc_stack import netns  # noqa: PLC0415

    lab_or_skip().close()  # skips where namespaces cannot be made
    dead = 2**22 + 7  # above Linux's default pid_max: no process has it
    name = f"{netns.PREFIX}-{dead}-abcdef-robot"
    subprocess.run(["ip", "netns", "add", name], check=True)
    try:
        assert name in netns.remove_stale()
    finally:
        subprocess.run(["ip", "netns", "del", name], capture_output=True, check=False)
    assert name not in subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
