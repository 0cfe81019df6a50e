"""The emulated controller runs the driver's URScript program through its interpreter, not a re-implementation:
each test changes the shipped program's text (a gain, the watchdog branch, the stop deceleration, the echo, the
motion that uses the loop's time) and the emulated arm behaves differently.

Tick by tick on the emulator's public interface (``run_script``, ``write_inputs``, ``step``), no sockets and
no clock; the joints follow the commanded speeds exactly (``tau_s=0``).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from drivers.ur10.urscript import speedj_program
from emulators.ur.config import EmulatorConfig
from emulators.ur.controller import URController
from emulators.ur.emulator import UREmulator
from emulators.ur.joint_source import FirstOrderJointModel
from emulators.ur.modes import RuntimeState
from emulators.ur.program import compile_script

Q0 = (0.0, -1.5, 1.2, -0.5, 0.3, 0.1)
DT_S = 1.0 / 125.0
REG = 24
WATCHDOG_S = 0.1
STOP_ACCEL = 2.0
SPEEDJ_ACCEL = 5.0


def shipped_program(**overrides: float) -> str:
    """The driver's program as it sends it (register 24, watchdog 0.1 s, stop deceleration 2 rad/s^2, the
    controller's backstop 10 s: out of the way unless a test asks for it)."""
    fields = {"speed_register": REG, "counter_register": REG, "watchdog_s": WATCHDOG_S,
              "stop_accel_rad_s2": STOP_ACCEL, "backstop_s": 10.0, **overrides}
    return speedj_program(**fields)  # type: ignore[arg-type]


def mutated(old: str, new: str, **overrides: float) -> str:
    text = shipped_program(**overrides)
    assert text.count(old) == 1, f"{old!r} is not once in the program"
    return text.replace(old, new)


@pytest.fixture
def emulator() -> Iterator[UREmulator]:
    config = EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0, q0=Q0)
    emu = UREmulator(config, FirstOrderJointModel(Q0, tau_s=0.0)).start(clock=False)
    emu.controller.power_on()
    emu.controller.brake_release()
    try:
        yield emu
    finally:
        emu.close()


class Driver:
    """Writes the registers as the driver does: six speeds, the acceleration and a new counter per command."""

    def __init__(self, emu: UREmulator) -> None:
        self.emu = emu
        self.counter = 0

    def command(self, qd: tuple[float, ...], ticks: int) -> list[np.ndarray]:
        """``qd`` with a new counter before each of ``ticks`` ticks; the arm's speed after each."""
        speeds = []
        for _ in range(ticks):
            self.counter += 1
            values: dict[str, float | int] = {f"input_double_register_{REG + i}": v for i, v in enumerate(qd)}
            values[f"input_double_register_{REG + 6}"] = SPEEDJ_ACCEL
            values[f"input_int_register_{REG}"] = self.counter
            self.emu.controller.write_inputs(values)
            speeds.append(self.step())
        return speeds

    def silent(self, ticks: int) -> list[np.ndarray]:
        """No new command for ``ticks`` ticks (the counter stalls); the arm's speed after each."""
        return [self.step() for _ in range(ticks)]

    def step(self) -> np.ndarray:
        self.emu.step()
        return np.array(self.emu.controller.values(["actual_qd"])["actual_qd"])

    @property
    def echo(self) -> int:
        return int(self.emu.controller.values([f"output_int_register_{REG}"])[f"output_int_register_{REG}"])


def run(emu: UREmulator, text: str) -> Driver:
    assert emu.run_script(text), emu.scripts_refused
    return Driver(emu)


QD = (0.4, 0.0, -0.2, 0.0, 0.0, 0.0)


def test_the_shipped_program_follows_the_commands_echoes_the_counter_and_stops_when_they_stall(
        emulator: UREmulator) -> None:
    driver = run(emulator, shipped_program())
    speeds = driver.command(QD, ticks=40)
    np.testing.assert_allclose(speeds[-1], QD, atol=1e-12)
    assert driver.echo == driver.counter
    held = driver.silent(round(WATCHDOG_S / DT_S) - 2)
    np.testing.assert_allclose(held[-1], QD, atol=1e-12)  # within the watchdog time the speed holds
    stopping = driver.silent(60)
    assert np.all(stopping[-1] == 0.0)
    leading = [s[0] for s in (held[-1], *stopping)]
    steps = -np.diff(leading)
    assert np.max(steps) == pytest.approx(STOP_ACCEL * DT_S)  # stopj(STOP_ACCEL) on the leading axis


def test_a_changed_gain_in_the_program_changes_the_arms_speed(emulator: UREmulator) -> None:
    driver = run(emulator, mutated("speedj(qd, accel, STEP_S)", "speedj(qd * 0.5, accel, STEP_S)"))
    speeds = driver.command(QD, ticks=40)
    np.testing.assert_allclose(speeds[-1], np.array(QD) * 0.5, atol=1e-12)


def test_without_the_watchdog_branch_the_arm_keeps_moving_when_the_commands_stall(emulator: UREmulator) -> None:
    text = mutated("if stale_s < WATCHDOG_S:", "if True:")
    driver = run(emulator, text)
    driver.command(QD, ticks=40)
    speeds = driver.silent(100)  # 0.8 s of silence, eight times the watchdog time
    np.testing.assert_allclose(speeds[-1], QD, atol=1e-12)
    program = emulator.controller.program
    assert program is not None and program.stops == 0


def test_without_the_watchdog_branch_the_controllers_rtde_watchdog_still_stops_the_program(
        emulator: UREmulator) -> None:
    driver = run(emulator, mutated("if stale_s < WATCHDOG_S:", "if True:", backstop_s=0.5))
    driver.command(QD, ticks=40)
    speeds = driver.silent(round(0.5 / DT_S) - 2)
    np.testing.assert_allclose(speeds[-1], QD, atol=1e-12)  # the program does not stop the arm
    speeds = driver.silent(3)
    assert np.all(speeds[-1] == 0.0) and emulator.controller.runtime_state is RuntimeState.STOPPED
    assert "input_int_register_24 not updated" in emulator.program_events[-1]


def test_without_the_backstop_the_program_plays_on_when_the_counter_is_never_updated(emulator: UREmulator) -> None:
    driver = run(emulator, mutated('rtde_set_watchdog("input_int_register_24", BACKSTOP_HZ, "stop")', "sync()",
                                   backstop_s=0.5))
    driver.command(QD, ticks=40)
    driver.silent(200)
    assert emulator.controller.runtime_state is RuntimeState.PLAYING and emulator.controller.watchdogs == []


def test_a_harder_stop_deceleration_in_the_program_stops_the_arm_sooner(emulator: UREmulator) -> None:
    def ticks_to_rest(text: str) -> int:
        driver = run(emulator, text)
        driver.command(QD, ticks=40)
        driver.silent(round(WATCHDOG_S / DT_S))
        for n in range(1, 400):
            if np.all(driver.step() == 0.0):
                return n
        raise AssertionError("never at rest")

    soft = ticks_to_rest(shipped_program())
    hard = ticks_to_rest(shipped_program(stop_accel_rad_s2=4.0 * STOP_ACCEL))
    assert hard < soft / 3


def test_a_program_that_does_not_echo_leaves_the_echo_register_alone(emulator: UREmulator) -> None:
    driver = run(emulator, mutated("write_output_integer_register(COUNTER_REG, counter)", "textmsg(counter)"))
    driver.command(QD, ticks=10)
    assert driver.echo == 0 and driver.counter == 10


def test_a_loop_that_uses_no_time_is_a_runaway_thread_and_the_program_stops(emulator: UREmulator) -> None:
    text = mutated("speedj(qd, accel, STEP_S)", "textmsg(qd)").replace("stopj(STOP_ACCEL)", "textmsg(0)")
    driver = run(emulator, text)  # nothing in the loop uses time
    driver.command(QD, ticks=3)
    assert emulator.controller.runtime_state is RuntimeState.STOPPED and emulator.controller.program is None
    assert any("runaway thread" in e for e in emulator.program_events), emulator.program_events


def test_a_new_command_moves_the_arm_in_the_period_it_arrives(emulator: UREmulator) -> None:
    driver = run(emulator, shipped_program())
    driver.silent(2)  # the program has started and read the counter
    speeds = driver.command(QD, ticks=1)  # the tick after the registers were written
    assert speeds[0][0] == pytest.approx(SPEEDJ_ACCEL * DT_S)  # speedj's first step toward QD[0] at its acceleration


def test_a_script_the_subset_does_not_have_is_refused_and_nothing_runs(emulator: UREmulator) -> None:
    assert not emulator.run_script(mutated("      stopj(STOP_ACCEL)\n", "      stopl(STOP_ACCEL)\n"))
    assert "unknown function 'stopl'" in emulator.scripts_refused[-1]
    assert emulator.controller.runtime_state is RuntimeState.STOPPED


# -- the interpreter on small programs ---------------------------------------------------------------------------


def controller_running(text: str, step_s: float = DT_S) -> URController:
    ctrl = URController(FirstOrderJointModel(Q0, tau_s=0.0), step_s=step_s)
    ctrl.power_on()
    ctrl.brake_release()
    assert ctrl.run_program(compile_script(text)) is None
    return ctrl


def outputs(ctrl: URController, *names: str) -> list[object]:
    values = ctrl.values(list(names))
    return [values[n] for n in names]


def test_scopes_threads_and_join_as_the_manual_describes() -> None:
    ctrl = controller_running("""\
def scopes():
  g = 1
  def bump():
    g = g + 1
    local shadow = 100
  end
  def shadowing():
    local g = 1000
    return g
  end
  thread counting():
    n = 0
    while n < 3:
      n = n + 1
      g = g + 10
      sync()
    end
  end
  bump()
  h = run counting()
  join h
  write_output_integer_register(0, g)
  write_output_integer_register(1, shadowing())
  write_output_integer_register(2, g)
end
""")
    for _ in range(10):
        ctrl.tick(DT_S)
    assert outputs(ctrl, "output_int_register_0", "output_int_register_1", "output_int_register_2") == [32, 1000, 32]
    assert ctrl.program is None and ctrl.runtime_state is RuntimeState.STOPPED  # the main body ended


def test_functions_lists_keywords_and_lines_that_continue() -> None:
    ctrl = controller_running("""\
def lists():
  def scale(v, k=2):
    return v * k
  end
  a = scale([1.0, 2.0])
  b = scale(k=3, v=[1.0, -1.0])
  c = [0.0, 0.0]
  c[1] = a[1] + b[1] -
    0.5
  if c[1] > 100 or
     c[1] < 0:
    c[0] = 1.0
  elif not (c[1] == 0.4):
    c[0] = 2.0
  end
  write_output_float_register(0, c[0])
  write_output_float_register(1, c[1])
  write_output_float_register(2, norm([3.0, 4.0]))
  write_output_float_register(3, get_steptime())
end
""", step_s=0.002)
    ctrl.tick(0.002)
    assert outputs(ctrl, *(f"output_double_register_{i}" for i in range(4))) == [2.0, 0.5, 5.0, 0.002]


def test_sleep_uses_whole_ticks_and_halt_ends_the_program() -> None:
    ctrl = controller_running("""\
write_output_integer_register(0, 1)
sleep(0.02)
write_output_integer_register(0, 2)
halt
write_output_integer_register(0, 3)
""")
    ctrl.tick(DT_S)
    assert outputs(ctrl, "output_int_register_0") == [1]
    ctrl.tick(DT_S)
    ctrl.tick(DT_S)  # 0.02 s: three ticks of 8 ms
    assert outputs(ctrl, "output_int_register_0") == [1]
    ctrl.tick(DT_S)
    assert outputs(ctrl, "output_int_register_0") == [2] and ctrl.program is None


def test_a_runtime_error_stops_the_program_and_names_the_line() -> None:
    events: list[str] = []
    ctrl = controller_running("def broken():\n  sync()\n  x = undefined_name + 1\nend\n")
    ctrl.on_program_event = lambda what, _error: events.append(what)
    ctrl.tick(DT_S)
    ctrl.tick(DT_S)
    assert ctrl.program is None and ctrl.runtime_state is RuntimeState.STOPPED
    assert events == ["Runtime error: broken: line 3: name 'undefined_name' is not defined"]


def test_kill_ends_a_thread() -> None:
    ctrl = controller_running("""\
def killing():
  thread forever():
    while True:
      write_output_integer_register(0, read_input_integer_register(0))
      sync()
    end
  end
  h = run forever()
  sleep(0.016)
  kill h
  while True:
    sync()
  end
end
""")
    ctrl.write_inputs({"input_int_register_0": 5})
    for _ in range(3):
        ctrl.tick(DT_S)
    assert outputs(ctrl, "output_int_register_0") == [5]
    ctrl.write_inputs({"input_int_register_0": 6})
    for _ in range(5):
        ctrl.tick(DT_S)
    assert outputs(ctrl, "output_int_register_0") == [5]  # killed: no longer copies
    assert ctrl.program is not None and ctrl.program.interpreter.threads == ["main"]


@pytest.mark.parametrize(("action", "state"), [("stop", RuntimeState.STOPPED), ("PAUSE", RuntimeState.PAUSED)])
def test_an_rtde_input_watchdog_acts_when_its_input_is_not_updated(action: str, state: RuntimeState) -> None:
    ctrl = controller_running(f"""\
def guarded():
  rtde_set_watchdog("input_int_register_3", 10, "{action}")
  while True:
    sync()
  end
end
""")
    for _ in range(40):  # 0.32 s, each tick with an update (the same value: an update all the same)
        ctrl.write_inputs({"input_int_register_3": 7})
        ctrl.tick(DT_S)
    assert ctrl.runtime_state is RuntimeState.PLAYING
    for _ in range(11):  # 96 ms since the last update (written before the last tick): within 1/10 Hz
        ctrl.tick(DT_S)
    assert ctrl.runtime_state is RuntimeState.PLAYING
    ctrl.tick(DT_S)
    ctrl.tick(DT_S)
    assert ctrl.runtime_state is state
