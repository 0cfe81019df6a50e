"""The command line as a package (stack_cli): its registry, its one stop flag, its number types, the typed
mission summary, and the planner loaded only for ``say``."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import pytest

from stack_cli.command import Command
from stack_cli.main import COMMANDS, build_parser, main
from stack_cli.monitor import MissionSummary, Spread, TaskResult
from stack_cli.stop import StopFlag
from stackbase.argtypes import COUNT, PORT, SECONDS, names, number, numbers

REPO = Path(__file__).resolve().parents[1]


def test_the_commands_are_listed_in_their_order_each_once() -> None:
    assert [c.name for c in COMMANDS] == ["up", "demo", "bench", "info", "bench-driver", "check", "inject", "event",
                                          "plan", "certs", "say", "settings", "replay", "compare", "plot", "profiles"]


def test_a_module_with_add_arguments_and_run_is_a_command_in_one_line() -> None:
    module = types.ModuleType("hello", "say hello to someone.\n\nMore words.")
    module.add_arguments = lambda p: p.add_argument("--name", default="you")  # type: ignore[attr-defined]
    module.run = lambda args: print(f"hello {args.name}") or 0  # type: ignore[attr-defined]
    command = Command.of("hello", module)
    assert command.help == "say hello to someone."
    parser = argparse.ArgumentParser(prog="x")
    command.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["hello", "--name", "Red"])
    assert args.func is module.run and args.name == "Red"  # type: ignore[attr-defined]


def test_only_the_chosen_command_defines_its_arguments() -> None:
    parser = build_parser(["check", "--profile", "sim"])
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert any(a.dest == "profile" for a in sub.choices["check"]._actions)
    assert not any(a.dest == "instruction" for a in sub.choices["say"]._actions)
    full = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert any(a.dest == "instruction" for a in full.choices["say"]._actions)


def test_help_and_other_commands_do_not_load_the_planner() -> None:
    code = ("import sys\nfrom stack_cli.main import build_parser\nbuild_parser(['check', '--profile', 'sim'])\n"
            "assert not [m for m in sys.modules if m.split('.')[0] in ('planner', 'htmpc')], 'planner loaded'\n"
            "build_parser(['--help'])\n"
            "assert not [m for m in sys.modules if m.split('.')[0] in ('planner', 'htmpc')], 'planner loaded'\n"
            "build_parser(['say', 'deliver to Red'])\nassert 'planner.language.cli' in sys.modules")
    subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True, timeout=120)


def test_the_stop_flag_is_set_by_sigterm_without_a_lock_and_waits_by_polling() -> None:
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        stop = StopFlag().install()
        assert not stop.is_set() and stop.wait(0.05) is False
        os.kill(os.getpid(), signal.SIGTERM)
        deadline = time.monotonic() + 10
        while not stop.is_set() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert stop.is_set() and stop.signum == signal.SIGTERM and stop.wait(0) is True
    finally:
        for signum, handler in before.items():
            signal.signal(signum, handler)
    other = StopFlag()
    threading.Timer(0.05, other.set).start()
    assert other.wait(10)  # set from another thread, as an Event (the benches' stop)


def test_a_stop_flag_off_the_main_thread_installs_nothing() -> None:
    handler = signal.getsignal(signal.SIGTERM)
    done = []
    thread = threading.Thread(target=lambda: done.append(StopFlag().install()))
    thread.start()
    thread.join(10)
    assert done and signal.getsignal(signal.SIGTERM) is handler


@pytest.mark.parametrize("parse, text, message", [
    (SECONDS, "0", "0 is not a finite number > 0 [s]"),
    (SECONDS, "nan", "nan is not a finite number > 0 [s]"),
    (SECONDS, "soon", "'soon' is not a finite number"),
    (COUNT, "0", "0 is not a whole number >= 1"),
    (COUNT, "1.5", "'1.5' is not a whole number"),
    (PORT, "70000", "70000 is not a port 0-65535"),
    (number(0.0, strict=True, words={"max": None}), "0", "0 is not a finite number > 0 (or 'max')"),
    (number(0.0), "-1", "-1 is not a finite number >= 0"),
    (number(1, integer=True), "0", "0 is not an integer >= 1"),
    (numbers(0.0, strict=True, unit="[Hz]"), "50,50", "'50,50' lists a value twice"),
    (numbers(0.0, strict=True, unit="[Hz]"), "50,-1", "-1 is not a finite number > 0 [Hz]"),
    (names, " , ", "' , ': expected a comma-separated list"),
])
def test_a_bad_number_is_refused_with_its_bound_and_unit(parse, text: str, message: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError) as error:
        parse(text)
    assert str(error.value) == message


def test_good_numbers_and_words_pass() -> None:
    assert SECONDS("2.5") == 2.5 and COUNT("3") == 3 and PORT("0") == 0 and names("a, b") == ("a", "b")
    assert number(0.0, strict=True, words={"max": None})("MAX") is None
    assert numbers(0.0, strict=True)("50,100") == (50.0, 100.0)


def test_the_summary_is_typed_and_its_json_keeps_the_demo_s_keys_in_order() -> None:
    summary = MissionSummary(finished=True, tasks_done=1, tasks_total=1, mission_time_s=3.0,
                             tasks={"t": TaskResult("ee", 0.01, None, 0.02, True, None)},
                             state_delay_ms=Spread.of([1.0, 2.0, 3.0]))
    data = summary.to_json()
    assert list(data) == ["finished", "tasks_done", "tasks_total", "stopped", "events", "mission_time_s",
                          "wall_time_s", "task_errors_m", "tasks", "controller", "state_delay_ms", "deadline_misses",
                          "node_deadline_misses", "node_dropped_messages", "node_last_detail", "supervisor_reports",
                          "interrupted", "backends", "recordings"]
    assert data["tasks"]["t"] == {"kind": "ee", "last_error_m": 0.01, "planner_error_m": None, "tolerance_m": 0.02,
                                  "done": True, "blocked_by": None}
    assert data["state_delay_ms"] == {"median": 2.0, "p99": 3.0, "n": 3}
    assert Spread.of([]) == Spread(None, None, 0)


def test_a_stop_flag_as_a_context_puts_the_handlers_before_back() -> None:
    before = signal.getsignal(signal.SIGINT)
    with StopFlag() as stop:
        assert signal.getsignal(signal.SIGINT) == stop._handler
    assert signal.getsignal(signal.SIGINT) is before


def test_a_reader_that_stops_early_gets_no_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    """``htmpc-stack settings | head -1``: the pipe's reader is gone; the command ends quietly with 141."""
    read_end, write_end = os.pipe()

    class ClosedPipe:
        def write(self, text: str) -> int:
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self) -> int:
            return write_end

        def flush(self) -> None:
            pass

    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    try:
        assert main(["settings"]) == 141
    finally:
        os.close(read_end)
        os.close(write_end)
