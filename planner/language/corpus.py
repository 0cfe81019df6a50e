"""The instruction corpus, read by the embedded backend: per kind, how many are planned or refused as
expected (correct), refused though they should plan or refused for another reason (refused), and planned
wrongly or planned though they should be refused (wrong); the frozen half (written before the reader, never
edited) apart from the rest; and the median time to plan one instruction.

``python -m planner.language.corpus [--verbose]``; exit status 1 if any
instruction is planned wrongly.

Corpus files (YAML, over the delivery scene): ``entries`` (or ``good`` / ``bad`` / ``more``), each with ``text``,
``kind``, and either the expected plan (``rounds``, ``steps`` in short notation: ``[deliver, person,
height_m?, item?]``, ``[pickup, place, height_m?, item?]``, ``[goto, target]``, ``[hold, target, height_m,
event-or-duration_s]``, ``[wait, event]``) or ``refuse``: the kind of reason (:data:`REFUSAL_REASONS`), with
optional ``error``: words the message must contain.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from planner.language.errors import REFUSAL_REASONS, InstructionError
from planner.language.expand import plan_instruction
from planner.language.scene import DEFAULT_SCENE, Scene, load_scene

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures"
FROZEN = FIXTURES / "instructions_frozen.yaml"
REST = FIXTURES / "instructions.yaml"
FROZEN_COMMIT = "99465b9"
"""The commit that froze :data:`FROZEN`, before the reader was written."""

Outcome = Literal["correct", "refused", "wrong"]


@dataclass(frozen=True)
class Entry:
    """One corpus instruction and what it must give."""

    text: str
    kind: str
    half: str
    plan: dict[str, Any] | None = None
    reason: str | None = None
    words: tuple[str, ...] = ()


@dataclass(frozen=True)
class Result:
    entry: Entry
    outcome: Outcome
    got: str
    seconds: float


def expected_plan(entry: dict[str, Any]) -> dict[str, Any]:
    """The JSON plan of a corpus entry's short step notation."""
    steps = []
    for short in entry["steps"]:
        action, name, *rest = short
        if action == "deliver":
            steps.append({"action": "deliver_to", "person": name, "height_m": _f((rest + [None])[0]),
                          "item": (rest + [None, None])[1]})
        elif action == "pickup":
            steps.append({"action": "pick_up_from", "place": name, "height_m": _f((rest + [None])[0]),
                          "item": (rest + [None, None])[1]})
        elif action == "goto":
            steps.append({"action": "go_to", "target": name})
        elif action == "hold":
            height, until = rest
            steps.append({"action": "hold_at_height", "target": name, "height_m": _f(height),
                          "until_event": until if isinstance(until, str) else None,
                          "duration_s": None if isinstance(until, str) else _f(until)})
        elif action == "wait":
            steps.append({"action": "wait_for_event", "event": name})
        else:
            raise ValueError(f"corpus step {short!r}: unknown action {action!r}")
    return {"rounds": entry["rounds"], "steps": steps}


def _f(value: Any) -> float | None:
    return None if value is None else float(value)


def load_corpus(path: Path, half: str) -> list[Entry]:
    """The entries of one corpus file (``entries``, or ``good`` and ``bad``)."""
    data = yaml.safe_load(path.read_text())
    raw = [e for key in ("entries", "good", "bad", "more") for e in data.get(key, [])]
    entries = []
    for e in raw:
        if "refuse" in e:
            if e["refuse"] not in REFUSAL_REASONS:
                raise ValueError(f"{path}: {e['text']!r}: refuse {e['refuse']!r} is not a reason kind")
            entries.append(Entry(e["text"], e["kind"], half, reason=e["refuse"],
                                 words=tuple(str(w) for w in e.get("error", ()))))
        else:
            entries.append(Entry(e["text"], e["kind"], half, plan=expected_plan(e)))
    return entries


def run(entry: Entry, scene: Scene) -> Result:
    """Plan one entry with the embedded backend and judge it."""
    start = time.perf_counter()
    try:
        planned = plan_instruction(entry.text, scene)
    except InstructionError as exc:
        seconds = time.perf_counter() - start
        got = f"refused ({exc.reason}): {exc}"
        if entry.reason is None:
            return Result(entry, "refused", got, seconds)
        message = str(exc).lower()
        ok = exc.reason == entry.reason and all(w.lower() in message for w in entry.words)
        return Result(entry, "correct" if ok else "refused", got, seconds)
    except Exception as exc:  # noqa: BLE001  (a reader bug: shown, counted as refused, never as a plan)
        return Result(entry, "refused", f"CRASH {type(exc).__name__}: {exc}", time.perf_counter() - start)
    seconds = time.perf_counter() - start
    plan = planned.plan.to_json()
    got = f"planned {plan}"
    if entry.plan is None:
        return Result(entry, "wrong", got, seconds)
    return Result(entry, "correct" if plan == entry.plan else "wrong", got, seconds)


def evaluate(scene: Scene | None = None, paths: Sequence[tuple[Path, str]] = ((FROZEN, "frozen"), (REST, "rest"))
             ) -> list[Result]:
    scene = scene or load_scene(DEFAULT_SCENE)
    return [run(e, scene) for path, half in paths for e in load_corpus(path, half)]


def table(results: Sequence[Result]) -> str:
    """Per half and kind: n, correct, refused, wrong; totals; the frozen half's accuracy; the median time."""
    lines = [f"{'half':<7} {'kind':<15} {'n':>4} {'correct':>8} {'refused':>8} {'wrong':>6}"]

    def row(half: str, kind: str, group: Sequence[Result]) -> str:
        counts = {o: sum(r.outcome == o for r in group) for o in ("correct", "refused", "wrong")}
        return (f"{half:<7} {kind:<15} {len(group):>4} {counts['correct']:>8} {counts['refused']:>8} "
                f"{counts['wrong']:>6}")

    for half in dict.fromkeys(r.entry.half for r in results):
        mine = [r for r in results if r.entry.half == half]
        for kind in sorted({r.entry.kind for r in mine}):
            lines.append(row(half, kind, [r for r in mine if r.entry.kind == kind]))
        lines.append(row(half, "(all)", mine))
    lines.append(row("both", "(all)", results))
    for half in dict.fromkeys(r.entry.half for r in results):
        mine = [r for r in results if r.entry.half == half]
        should = [r for r in mine if r.entry.plan is not None]
        right = sum(r.outcome == "correct" for r in should)
        refusals = [r for r in mine if r.entry.reason is not None]
        lines.append(f"{half}: {right} of {len(should)} that should plan are planned correctly "
                     f"({100.0 * right / max(len(should), 1):.1f} %); {sum(r.outcome == 'correct' for r in refusals)} "
                     f"of {len(refusals)} refusals for the expected reason; wrong: "
                     f"{sum(r.outcome == 'wrong' for r in mine)}")
    median_ms = 1000.0 * statistics.median(r.seconds for r in results)
    lines.append(f"median planning time: {median_ms:.2f} ms per instruction ({len(results)} instructions, the "
                 f"embedded backend, expansion included; max {1000.0 * max(r.seconds for r in results):.1f} ms)")
    lines.append(f"frozen half: {_relative(FROZEN)} (frozen at commit {FROZEN_COMMIT})")
    return "\n".join(lines)


def _relative(path: Path) -> str:
    try:
        return str(path.relative_to(ROOT))
    except ValueError:
        return str(path)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m planner.language.corpus", description=__doc__.split("\n")[0])
    parser.add_argument("--verbose", "-v", action="store_true", help="also list every entry not correct")
    args = parser.parse_args(argv)
    results = evaluate()
    print(table(results))
    if args.verbose:
        for r in results:
            if r.outcome != "correct":
                expected = r.entry.plan if r.entry.plan is not None else f"refuse ({r.entry.reason})"
                print(f"\n[{r.outcome}] {r.entry.half}/{r.entry.kind}: {r.entry.text!r}\n  expected {expected}\n"
                      f"  got {r.got}")
    return 1 if any(r.outcome == "wrong" for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
