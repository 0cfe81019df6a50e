"""The syntax tree of a URScript program: expressions and statements, each statement with its source line.

Built by :mod:`emulators.ur.urscript.parser`, run by :mod:`emulators.ur.urscript.interpreter`. Frozen
dataclasses; a block is a tuple of statements.
"""

from __future__ import annotations

from dataclasses import dataclass

# -- expressions ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Constant:
    """A number (int or float), a string or a boolean."""

    value: int | float | str | bool


@dataclass(frozen=True)
class Name:
    id: str
    line: int


@dataclass(frozen=True)
class ListLiteral:
    items: tuple[Expr, ...]


@dataclass(frozen=True)
class Index:
    base: Expr
    index: Expr


@dataclass(frozen=True)
class Call:
    func: str
    args: tuple[Expr, ...]
    kwargs: tuple[tuple[str, Expr], ...]
    line: int


@dataclass(frozen=True)
class Unary:
    op: str  # "-", "+", "not"
    operand: Expr


@dataclass(frozen=True)
class Binary:
    op: str  # "+", "-", "*", "/", "%", "==", "!=", "<", "<=", ">", ">=", "and", "or"
    left: Expr
    right: Expr


Expr = Constant | Name | ListLiteral | Index | Call | Unary | Binary


# -- statements ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Assign:
    """``[global|local] target = value``; ``target`` a name or ``name[index]``; ``value`` may be :class:`Run`."""

    scope: str | None
    target: Name | Index
    value: Expr | Run
    line: int


@dataclass(frozen=True)
class Run:
    """``run thread_name()``: starts a thread, its value the thread's handle."""

    thread: str
    line: int


@dataclass(frozen=True)
class ExprStatement:
    expr: Expr
    line: int


@dataclass(frozen=True)
class If:
    branches: tuple[tuple[Expr, Block], ...]  # if, then each elif
    orelse: Block | None
    line: int


@dataclass(frozen=True)
class While:
    condition: Expr
    body: Block
    line: int


@dataclass(frozen=True)
class Param:
    name: str
    default: Expr | None


@dataclass(frozen=True)
class Def:
    name: str
    params: tuple[Param, ...]
    body: Block
    line: int


@dataclass(frozen=True)
class Thread:
    name: str
    body: Block
    line: int


@dataclass(frozen=True)
class Return:
    value: Expr | None
    line: int


@dataclass(frozen=True)
class Break:
    line: int


@dataclass(frozen=True)
class Continue:
    line: int


@dataclass(frozen=True)
class Halt:
    line: int


@dataclass(frozen=True)
class Join:
    handle: str
    line: int


@dataclass(frozen=True)
class Kill:
    handle: str
    line: int


Statement = Assign | ExprStatement | If | While | Def | Thread | Return | Break | Continue | Halt | Join | Kill
Block = tuple[Statement, ...]


@dataclass(frozen=True)
class Program:
    """A whole script: ``def name(): ... end`` (its body and name), or bare statements (named ``name``)."""

    name: str
    body: Block
