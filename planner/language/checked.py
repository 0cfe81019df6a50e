"""Both backends at once: the embedded reader's plan and the language model's plan, compared; the plan runs
only if they agree, and a disagreement is refused with both plans shown.

Agreement is on what moves the robot: the rounds and, per step, the action, the entity, the height, the
event and the time (the free-text ``item``, for people reading the plan, is not compared; the embedded
reader's is kept). When the embedded reader refuses, the instruction is refused for its reason, with the
model's plan shown beside it; a model that cannot be asked (down, too slow, no valid plan) is a
:class:`~planner.language.errors.LanguageModelError`: nothing is planned, nothing falls back.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from planner.language.errors import InstructionError
from planner.language.expand import PlanBackend
from planner.language.plan import DeliverTo, InstructionPlan, PickUpFrom, render_plan
from planner.language.scene import Scene


def motion(plan: InstructionPlan) -> dict[str, Any]:
    """What of ``plan`` moves the robot: its JSON form without the steps' items."""
    steps = [replace(s, item=None) if isinstance(s, DeliverTo | PickUpFrom) else s for s in plan.steps]
    return InstructionPlan(tuple(steps), plan.rounds).to_json()


class CheckedBackend:
    """Plans with ``embedded`` and ``model`` and keeps the plan only if they agree (see the module docstring)."""

    name = "checked"

    def __init__(self, embedded: PlanBackend, model: PlanBackend) -> None:
        self.embedded = embedded
        self.model = model

    def plan(self, text: str, scene: Scene) -> InstructionPlan:
        refusal: InstructionError | None = None
        try:
            mine = self.embedded.plan(text, scene)
        except InstructionError as exc:
            refusal, mine = exc, None
        try:
            theirs = self.model.plan(text, scene)
        except InstructionError as exc:  # the model refused too (an empty instruction, say)
            if refusal is not None:
                raise refusal from exc
            assert mine is not None
            raise InstructionError(_disagree(render_plan(mine), f"refused: {exc}"), "disagreement") from exc
        if refusal is not None:
            raise InstructionError(f"{refusal}\n(the embedded reader refused, so nothing is planned; the language "
                                   f"model's plan was:\n{_indent(render_plan(theirs))})", refusal.reason) from refusal
        assert mine is not None
        if motion(mine) != motion(theirs):
            raise InstructionError(_disagree(render_plan(mine), render_plan(theirs)), "disagreement")
        return mine


def _disagree(mine: str, theirs: str) -> str:
    return (f"the embedded reader and the language model disagree; nothing planned.\nembedded reader:\n"
            f"{_indent(mine)}\nlanguage model:\n{_indent(theirs)}")


def _indent(text: str) -> str:
    return "\n".join("  " + line for line in text.splitlines())
