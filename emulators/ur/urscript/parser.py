"""URScript text -> :class:`~emulators.ur.urscript.nodes.Program`, with a ``lark`` LALR grammar.

The subset: ``def`` (with parameters and defaults), ``thread``, ``run``, ``join``, ``kill``, ``global`` and
``local`` assignments (a name or ``name[index]``), ``if`` / ``elif`` / ``else``, ``while``, ``break``,
``continue``, ``return``, ``halt``, calls with positional and keyword arguments, numbers, strings,
``True`` / ``False``, lists and indexing, ``+ - * / %``, comparisons, ``and``, ``or``, ``not``. Blocks end
with ``end``; indentation means nothing. A statement ends at the end of its line, except inside brackets or
after an operator or a comma: there the line continues, as in Universal_Robots_Client_Library@c5d1e26c
resources/external_control.urscript:640-643 (a condition continued after ``or``) and :990-994 (a call's
arguments over several lines). ``#`` starts a comment.

A script is one ``def`` without parameters (the program, named by it, as URCL sends external_control), or
bare statements (a program named ``unnamed``). Anything else the grammar does not know (pose literals
``p[...]``, ``for``, ``enter_critical``, ``sec``) is a :class:`CompileError` naming the line.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from lark import Lark, Token, Transformer, UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from emulators.ur.urscript import nodes as n
from emulators.ur.urscript.errors import CompileError

GRAMMAR = r"""
start: _NL? statement*

?statement: simple _NL
          | compound

?simple: assign | expr_statement | return_ | break_ | continue_ | halt_ | join_ | kill_

assign: (GLOBAL | LOCAL)? postfix "=" (expr | run_)
GLOBAL: "global"
LOCAL: "local"
run_: "run" NAME "(" ")"
expr_statement: expr
return_: RETURN expr?
break_: BREAK
continue_: CONTINUE
halt_: HALT
join_: JOIN NAME
kill_: KILL NAME
RETURN: "return"
BREAK: "break"
CONTINUE: "continue"
HALT: "halt"
JOIN: "join"
KILL: "kill"

?compound: if_ | while_ | def_ | thread_
if_: IF expr ":" _NL statement* elif_* else_? "end" _NL
elif_: "elif" expr ":" _NL statement*
else_: "else" ":" _NL statement*
while_: WHILE expr ":" _NL statement* "end" _NL
def_: DEF NAME "(" [param ("," param)*] ")" ":" _NL statement* "end" _NL
param: NAME ["=" expr]
thread_: THREAD NAME "(" ")" ":" _NL statement* "end" _NL
IF: "if"
WHILE: "while"
DEF: "def"
THREAD: "thread"

?expr: or_expr
?or_expr: and_expr | or_expr "or" and_expr      -> or_
?and_expr: not_expr | and_expr "and" not_expr   -> and_
?not_expr: comparison | "not" not_expr          -> not_
?comparison: sum
           | sum "==" sum                       -> eq
           | sum "!=" sum                       -> ne
           | sum "<" sum                        -> lt
           | sum "<=" sum                       -> le
           | sum ">" sum                        -> gt
           | sum ">=" sum                       -> ge
?sum: product | sum "+" product -> add | sum "-" product -> sub
?product: unary | product "*" unary -> mul | product "/" unary -> div | product "%" unary -> mod
?unary: postfix | "-" unary -> neg | "+" unary -> pos
?postfix: atom
        | postfix "[" expr "]"                  -> index
        | NAME "(" [arg ("," arg)*] ")"         -> call
?arg: expr
    | NAME "=" expr                             -> kwarg
?atom: NUMBER                                   -> number
     | STRING                                   -> string
     | "True"                                   -> true
     | "False"                                  -> false
     | NAME                                     -> var
     | "[" [expr ("," expr)*] "]"               -> list_
     | "(" expr ")"

NAME: /[A-Za-z_][A-Za-z0-9_]*/
NUMBER: /(\d+\.\d*|\.\d+)([eE][-+]?\d+)?|\d+[eE][-+]?\d+|\d+/
STRING: /"[^"\n]*"|'[^'\n]*'/
COMMENT: /#[^\n]*/
_NL: /\r?\n/
%ignore /[ \t\f\r]+/
%ignore COMMENT
"""

_OPENING, _CLOSING = {"(", "["}, {")", "]"}
_CONTINUES = {"(", "[", ",", "=", "+", "-", "*", "/", "%", "==", "!=", "<", "<=", ">", ">=", "and", "or", "not"}
"""After these a line break does not end the statement."""


class _LineJoiner:
    """The postlexer: drops line breaks inside brackets, after a token that continues the line and at the start,
    folds runs of them into one, and ends the text with one."""

    always_accept = ("_NL",)

    def process(self, stream: Iterator[Token]) -> Iterator[Token]:
        depth = 0
        previous: Token | None = None
        for token in stream:
            if token.type == "_NL":
                if depth > 0 or previous is None or previous.type == "_NL" or str(previous) in _CONTINUES:
                    continue
            elif token in _OPENING:
                depth += 1
            elif token in _CLOSING:
                depth = max(0, depth - 1)
            previous = token
            yield token
        if previous is not None and previous.type != "_NL":
            yield Token("_NL", "\n", line=previous.line)

    def __call__(self, stream: Iterator[Token]) -> Iterator[Token]:  # lark calls a postlexer as a function, too
        return self.process(stream)


def _line(token: Any) -> int:
    return int(getattr(token, "line", 0) or 0)


def _binary(op: str) -> Any:
    """The transformer callback of a binary operator's rule."""

    def rule(_self: object, items: list[Any]) -> n.Binary:
        return n.Binary(op, items[0], items[1])

    return rule


class _ToNodes(Transformer[Token, Any]):
    """The parse tree -> :mod:`nodes`."""

    # -- expressions ---------------------------------------------------------------------------------------

    def number(self, items: list[Token]) -> n.Constant:
        text = str(items[0])
        return n.Constant(float(text) if any(c in text for c in ".eE") else int(text))

    def string(self, items: list[Token]) -> n.Constant:
        return n.Constant(str(items[0])[1:-1])

    def true(self, _items: list[Any]) -> n.Constant:
        return n.Constant(True)

    def false(self, _items: list[Any]) -> n.Constant:
        return n.Constant(False)

    def var(self, items: list[Token]) -> n.Name:
        return n.Name(str(items[0]), _line(items[0]))

    def list_(self, items: list[Any]) -> n.ListLiteral:
        return n.ListLiteral(tuple(i for i in items if i is not None))

    def index(self, items: list[Any]) -> n.Index:
        return n.Index(items[0], items[1])

    def kwarg(self, items: list[Any]) -> tuple[str, n.Expr]:
        return str(items[0]), items[1]

    def call(self, items: list[Any]) -> n.Call:
        name, *args = items
        positional: list[n.Expr] = []
        keywords: list[tuple[str, n.Expr]] = []
        for arg in args:
            if arg is None:
                continue
            if isinstance(arg, tuple):
                keywords.append(arg)
            elif keywords:
                raise CompileError(f"line {_line(name)}: {name}(): a positional argument after a keyword argument")
            else:
                positional.append(arg)
        return n.Call(str(name), tuple(positional), tuple(keywords), _line(name))

    or_ = _binary("or")
    and_ = _binary("and")
    eq, ne, lt, le, gt, ge = (_binary(op) for op in ("==", "!=", "<", "<=", ">", ">="))
    add, sub, mul, div, mod = (_binary(op) for op in ("+", "-", "*", "/", "%"))

    def not_(self, items: list[Any]) -> n.Unary:
        return n.Unary("not", items[0])

    def neg(self, items: list[Any]) -> n.Unary:
        return n.Unary("-", items[0])

    def pos(self, items: list[Any]) -> n.Unary:
        return n.Unary("+", items[0])

    # -- statements ----------------------------------------------------------------------------------------

    def run_(self, items: list[Token]) -> n.Run:
        return n.Run(str(items[0]), _line(items[0]))

    def assign(self, items: list[Any]) -> n.Assign:
        scope = str(items[0]) if isinstance(items[0], Token) and items[0].type in ("GLOBAL", "LOCAL") else None
        target, value = items[-2], items[-1]
        match target:
            case n.Name(line=line) | n.Index(base=n.Name(line=line)):
                return n.Assign(scope, target, value, line)
        raise CompileError(f"line {_expr_line(target)}: cannot assign to this expression (a name or name[index])")

    def expr_statement(self, items: list[Any]) -> n.ExprStatement:
        return n.ExprStatement(items[0], _expr_line(items[0]))

    def return_(self, items: list[Any]) -> n.Return:
        return n.Return(items[1] if len(items) > 1 else None, _line(items[0]))

    def break_(self, items: list[Token]) -> n.Break:
        return n.Break(_line(items[0]))

    def continue_(self, items: list[Token]) -> n.Continue:
        return n.Continue(_line(items[0]))

    def halt_(self, items: list[Token]) -> n.Halt:
        return n.Halt(_line(items[0]))

    def join_(self, items: list[Token]) -> n.Join:
        return n.Join(str(items[1]), _line(items[0]))

    def kill_(self, items: list[Token]) -> n.Kill:
        return n.Kill(str(items[1]), _line(items[0]))

    def elif_(self, items: list[Any]) -> tuple[n.Expr, n.Block]:
        return items[0], tuple(items[1:])

    def else_(self, items: list[Any]) -> tuple[str, n.Block]:
        return "else", tuple(items)

    def if_(self, items: list[Any]) -> n.If:
        keyword, condition, *rest = items
        body: list[n.Statement] = []
        branches: list[tuple[n.Expr, n.Block]] = []
        orelse: n.Block | None = None
        for item in rest:
            if isinstance(item, tuple) and item and item[0] == "else":
                orelse = item[1]
            elif isinstance(item, tuple):
                branches.append(item)
            else:
                body.append(item)
        return n.If(((condition, tuple(body)), *branches), orelse, _line(keyword))

    def while_(self, items: list[Any]) -> n.While:
        return n.While(items[1], tuple(items[2:]), _line(items[0]))

    def param(self, items: list[Any]) -> n.Param:
        return n.Param(str(items[0]), items[1] if len(items) > 1 else None)

    def def_(self, items: list[Any]) -> n.Def:
        keyword, name, *rest = items
        params = tuple(p for p in rest if isinstance(p, n.Param))
        body = tuple(s for s in rest if s is not None and not isinstance(s, n.Param))
        return n.Def(str(name), params, body, _line(keyword))

    def thread_(self, items: list[Any]) -> n.Thread:
        return n.Thread(str(items[1]), tuple(items[2:]), _line(items[0]))

    def start(self, items: list[Any]) -> n.Block:
        return tuple(items)


def _expr_line(expr: n.Expr) -> int:
    match expr:
        case n.Name(line=line) | n.Call(line=line):
            return line
        case n.Index(base=base):
            return _expr_line(base)
        case n.Unary(operand=operand):
            return _expr_line(operand)
        case n.Binary(left=left):
            return _expr_line(left)
    return 0


_PARSER = Lark(GRAMMAR, parser="lalr", lexer="contextual", postlex=_LineJoiner(), propagate_positions=False,
               maybe_placeholders=True)


def parse(text: str) -> n.Program:
    """The program ``text`` holds; :class:`CompileError` (with the line) if it is not URScript of the subset."""
    try:
        tree = _PARSER.parse(text)
    except UnexpectedEOF:
        raise CompileError("the script ends inside a block (a missing 'end'?)") from None
    except UnexpectedToken as error:
        token = error.token
        if token.type == "$END":
            raise CompileError("the script ends inside a block (a missing 'end'?)") from None
        raise CompileError(f"line {error.line}: syntax error at {str(token)!r} (outside the emulator's URScript "
                           "subset?)") from None
    except UnexpectedCharacters as error:
        raise CompileError(f"line {error.line}: unexpected character {error.char!r}") from None
    except UnexpectedInput as error:  # pragma: no cover - the other lark errors
        raise CompileError(f"line {error.line}: {error}") from None
    body: n.Block = _ToNodes().transform(tree)
    if len(body) == 1 and isinstance(body[0], n.Def) and not body[0].params:
        return n.Program(body[0].name, body[0].body)
    return n.Program("unnamed", body)


__all__ = ["GRAMMAR", "parse"]
