"""A subcommand of ``htmpc-stack``: its name, its help, its arguments and what it runs."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any


@dataclass(frozen=True)
class Command:
    """One subcommand: ``add_arguments(parser)`` defines its options, ``run(args)`` returns its exit status."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], Any]
    run: Callable[[argparse.Namespace], int]
    description: str | None = None
    """The text of ``htmpc-stack NAME --help`` (default: :attr:`help`)."""

    @classmethod
    def of(cls, name: str, module: ModuleType, help: str | None = None) -> Command:  # noqa: A002
        """The command a module defines with ``add_arguments(parser)`` and ``run(args)``; its help is ``help``,
        else the module's ``HELP``, else the first line of its docstring (a one-line registration)."""
        text = help or getattr(module, "HELP", None) or (module.__doc__ or name).strip().splitlines()[0]
        return cls(name, text, module.add_arguments, module.run)

    def register(self, sub: Any, *, arguments: bool = True) -> argparse.ArgumentParser:
        """Add the command to the subparsers ``sub``, with its arguments unless not ``arguments`` (a command not
        chosen: its name and help only); its ``run`` becomes ``args.func``."""
        parser = sub.add_parser(self.name, help=self.help, description=self.description or self.help)
        if arguments:
            self.add_arguments(parser)
        parser.set_defaults(func=self.run)
        return parser
