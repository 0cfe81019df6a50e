"""``htmpc-stack say``: plan a verbal instruction. ``--dry-run`` prints the plan and the task sequence
without a stack (this module); the live path (send it to a running stack) belongs to the task manager.

:func:`add_say_arguments` defines the subcommand's options for both paths; :func:`say_main` parses them
and runs the dry run (``stack_cli.say`` adds these options to ``htmpc-stack say``, importing this module only
when ``say`` is the command given).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from planner.language.scene import DEFAULT_SCENE
from stackbase.errors import StackError

if TYPE_CHECKING:
    from planner.language.expand import PlanBackend

LiveSay = Callable[[argparse.Namespace], int]
"""The live path: runs ``say`` against a stack from the parsed options; returns the exit status."""

EXIT_UNPLANNABLE = 1
"""Exit status of a dry run whose instruction cannot be planned."""
EXIT_USAGE = 2


def add_say_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``say`` (shared by the dry run and the live path)."""
    parser.add_argument("instruction", help="the instruction, in quotes: \"deliver to Red, Blue, then Yellow\"")
    parser.add_argument("--dry-run", action="store_true",
                        help="print the plan and the task sequence, start nothing (exit 1 if it cannot be planned)")
    parser.add_argument("--scene", default=str(DEFAULT_SCENE),
                        help=f"scene file naming the people and places ({_relative(DEFAULT_SCENE)})")
    parser.add_argument("--backend", choices=("grammar", "llm", "checked"), default="grammar",
                        help="grammar: the embedded reader (default); llm: an OpenAI-compatible server; checked: "
                             "both, and the plan runs only if they agree (a disagreement is refused, both shown)")
    parser.add_argument("--llm-url", default=None,
                        help="the LLM server's API root (default $HTMPC_LLM_URL or http://127.0.0.1:8080/v1)")
    parser.add_argument("--llm-model", default=None, help="model name for the LLM server ($HTMPC_LLM_MODEL)")
    parser.add_argument("--llm-timeout", type=float, default=None,
                        help="seconds to wait for the LLM's answer ($HTMPC_LLM_TIMEOUT_S or 30)")
    parser.add_argument("--arch", choices=("ht", "st"), default="ht",
                        help="ht: hierarchical-task architecture, window L = 2 (default); st: single-task, L = 1")
    return parser


def say_parser(prog: str = "htmpc-stack say") -> argparse.ArgumentParser:
    description = "plan a verbal instruction into a mission (with --dry-run: print it, start nothing)"
    return add_say_arguments(argparse.ArgumentParser(prog=prog, description=description))


def say_main(argv: Sequence[str], live: LiveSay | None = None) -> int:
    """``say`` with its words ``argv``: the dry run, or ``live`` (the task manager's path) without --dry-run."""
    args = say_parser().parse_args(list(argv))
    if args.dry_run:
        return say_dry_run(args.instruction, args.scene, args.backend, args.arch, llm_url=args.llm_url,
                           llm_model=args.llm_model, llm_timeout=args.llm_timeout)
    if live is None:
        print("htmpc-stack say: the live path (a running stack) is not available here; use --dry-run",
              file=sys.stderr)
        return EXIT_USAGE
    return live(args)


def say_dry_run(text: str, scene_path: str | Path, backend: str, architecture: str, *,
                llm_url: str | None = None, llm_model: str | None = None, llm_timeout: float | None = None) -> int:
    """Plan ``text`` in the scene at ``scene_path`` and print the plan and the task sequence: 0; an
    instruction that cannot be planned (or a broken scene, an LLM that fails): the reason on stderr, 1."""
    from planner.language.expand import make_backend, plan_instruction  # noqa: PLC0415
    from planner.language.scene import load_scene  # noqa: PLC0415

    try:
        scene = load_scene(scene_path)
        if backend == "llm":
            chosen = _llm(llm_url, llm_model, llm_timeout)
        elif backend == "checked":
            from planner.language.checked import CheckedBackend  # noqa: PLC0415

            chosen = CheckedBackend(make_backend("grammar"), _llm(llm_url, llm_model, llm_timeout))
        else:
            chosen = make_backend(backend)
        planned = plan_instruction(text, scene, backend=chosen, architecture=architecture)  # type: ignore[arg-type]
    except StackError as exc:
        message = str(exc) if str(exc).startswith("cannot plan") else f"cannot plan {text!r}: {exc}"
        print(f"htmpc-stack say: {message}", file=sys.stderr)
        return EXIT_UNPLANNABLE
    print(f"instruction: {text}")
    print(f"scene: {scene.name} ({scene_path}); backend: {backend}; architecture: {architecture.upper()}-Arch")
    print(planned.render())
    return 0


def _llm(url: str | None, model: str | None, timeout: float | None) -> PlanBackend:
    from planner.language.llm import LLMBackend, LLMSettings  # noqa: PLC0415

    defaults = LLMSettings()
    return LLMBackend(LLMSettings(base_url=url or defaults.base_url, model=model or defaults.model,
                                  timeout_s=defaults.timeout_s if timeout is None else timeout))


def _relative(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)
