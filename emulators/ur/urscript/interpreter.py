"""Runs a URScript :class:`~emulators.ur.urscript.nodes.Program` as the controller does: threads in control ticks.

Each thread (the program's main body, and every ``run`` thread) is a Python generator. On every control tick
(:meth:`Interpreter.tick`) each live thread, in the order it was started, runs until it uses "physical time":
a blocking builtin (``sync()``, ``sleep``, a motion command) yields how many ticks it takes, and the thread
resumes that many ticks later. A thread that runs :data:`RUNAWAY_STATEMENTS` statements in one tick without
using time is a runaway thread: the program fails, as a controller stops a thread that never ``sync()``\\ s.
The program ends when its main body ends (every thread with it), at ``halt``, or at a runtime error
(:class:`ScriptRuntimeError`, with the line).

Scopes, as the URScript manual describes them: variables assigned in the program's body are global; in a
function or thread a variable is local unless declared ``global``, or, with no qualifier, when a global of that
name exists (a "free" variable is looked up among the globals first). ``local`` forces a local. A list is
copied when assigned. Numbers: ``/`` divides as floats; lists add, subtract and scale element-wise.

The builtins (register reads and writes, motion, ``sync``) are the host's (:class:`Builtin`), so this module
knows no controller. A name called but neither a builtin nor a ``def`` / ``thread`` of the script is a
:class:`CompileError` before the program starts (:func:`compile_program`).
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from emulators.ur.urscript import nodes as n
from emulators.ur.urscript.errors import CompileError, ScriptRuntimeError, ScriptValueError
from emulators.ur.urscript.values import Value, arith, copy_value, list_position, negate, operate, truth

RUNAWAY_STATEMENTS = 100_000
"""Statements a thread may run in one tick without using time before it is a runaway thread."""

Wait = Generator[int, None, Value]
"""A blocking call: yields the ticks it takes, returns its value."""


@dataclass(frozen=True)
class Builtin:
    """A function the controller provides. ``call(args, kwargs)`` returns the value; a ``blocking`` builtin's call
    returns a generator that yields the ticks it waits (at least 1 each) and returns the value."""

    call: Callable[[list[Value], dict[str, Value]], Any]
    blocking: bool = False


class _Break(Exception):
    pass


class _Continue(Exception):
    pass


class _Return(Exception):  # noqa: N818  (a control signal, not an error)
    def __init__(self, value: Value) -> None:
        self.value = value


class _Halt(Exception):  # noqa: N818
    pass


class _Runaway(Exception):  # noqa: N818
    pass


@dataclass
class ThreadHandle:
    """What ``run`` returns; ``join`` waits for it, ``kill`` ends it."""

    name: str
    number: int
    alive: bool = True


@dataclass
class _Scope:
    """A function's or thread's locals; ``body`` is the program's body (every assignment global)."""

    locals: dict[str, Value] = field(default_factory=dict)
    declared_local: set[str] = field(default_factory=set)
    declared_global: set[str] = field(default_factory=set)
    body: bool = False


@dataclass
class _ScriptThread:
    handle: ThreadHandle
    run: Generator[int, None, None]
    wake_tick: int = 0


@dataclass(frozen=True)
class CompiledProgram:
    """A parsed program with its functions and threads collected and every call checked."""

    program: n.Program
    functions: Mapping[str, n.Def]
    threads: Mapping[str, n.Thread]


def _walk(block: n.Block) -> Iterable[n.Statement]:
    for statement in block:
        yield statement
        match statement:
            case n.If(branches=branches, orelse=orelse):
                for _, body in branches:
                    yield from _walk(body)
                if orelse is not None:
                    yield from _walk(orelse)
            case n.While(body=body) | n.Def(body=body) | n.Thread(body=body):
                yield from _walk(body)


def _calls(statement: n.Statement) -> Iterable[n.Call]:
    def expr_calls(expr: object) -> Iterable[n.Call]:
        match expr:
            case n.Call(args=args, kwargs=kwargs):
                yield expr
                for arg in (*args, *(v for _, v in kwargs)):
                    yield from expr_calls(arg)
            case n.ListLiteral(items=items):
                for item in items:
                    yield from expr_calls(item)
            case n.Index(base=base, index=index):
                yield from expr_calls(base)
                yield from expr_calls(index)
            case n.Unary(operand=operand):
                yield from expr_calls(operand)
            case n.Binary(left=left, right=right):
                yield from expr_calls(left)
                yield from expr_calls(right)

    match statement:
        case n.Assign(target=target, value=value):
            yield from expr_calls(target)
            yield from expr_calls(value)
        case n.ExprStatement(expr=expr) | n.While(condition=expr):
            yield from expr_calls(expr)
        case n.If(branches=branches):
            for condition, _ in branches:
                yield from expr_calls(condition)
        case n.Return(value=value) if value is not None:
            yield from expr_calls(value)
        case n.Def(params=params):
            for param in params:
                yield from expr_calls(param.default)


def compile_program(program: n.Program, builtins: Iterable[str]) -> CompiledProgram:
    """Collect the program's ``def``\\ s and ``thread``\\ s and check that every call names one of them or a
    builtin, and every ``run`` a thread (:class:`CompileError` otherwise, as the controller's compiler refuses an
    undefined function)."""
    known = set(builtins)
    functions: dict[str, n.Def] = {}
    threads: dict[str, n.Thread] = {}
    statements = list(_walk(program.body))
    for statement in statements:
        match statement:
            case n.Def(name=name, line=line) | n.Thread(name=name, line=line):
                if name in functions or name in threads or name in known:
                    raise CompileError(f"line {line}: {name!r} is defined twice (or is a builtin)")
                if isinstance(statement, n.Def):
                    functions[name] = statement
                else:
                    threads[name] = statement
    for statement in statements:
        for call in _calls(statement):
            if call.func in threads:
                raise CompileError(f"line {call.line}: {call.func!r} is a thread: start it with run {call.func}()")
            if call.func not in functions and call.func not in known:
                raise CompileError(f"line {call.line}: unknown function {call.func!r} (the emulator's URScript "
                                   f"subset has {', '.join(sorted(known))} and the script's own functions)")
        if isinstance(statement, n.Assign) and isinstance(statement.value, n.Run) \
                and statement.value.thread not in threads:
            raise CompileError(f"line {statement.line}: run {statement.value.thread}(): no such thread")
    return CompiledProgram(program, functions, threads)


class Interpreter:
    """One running program; :meth:`tick` runs one control tick of every thread."""

    def __init__(self, compiled: CompiledProgram, builtins: Mapping[str, Builtin]) -> None:
        self.compiled = compiled
        self.name = compiled.program.name
        self._builtins = builtins
        self.globals: dict[str, Value] = {}
        self.ticks = 0
        self.finished = False
        self._statements = 0
        self._threads: list[_ScriptThread] = []
        self._numbers = 0
        main = ThreadHandle("main", 0)
        self._threads.append(_ScriptThread(main, self._thread_body(compiled.program.body, _Scope(body=True)), 1))

    # -- running -----------------------------------------------------------------------------------------------

    def tick(self) -> None:
        """One control tick: every thread due runs until it uses time. :class:`ScriptRuntimeError` if the program
        fails (it is then finished)."""
        if self.finished:
            return
        self.ticks += 1
        for thread in list(self._threads):
            if not thread.handle.alive or thread.wake_tick > self.ticks:
                continue
            self._statements = 0
            try:
                thread.wake_tick = self.ticks + max(1, next(thread.run))
            except StopIteration:
                thread.handle.alive = False
                if thread.handle.number == 0:
                    self._end()
                    return
            except _Halt:
                self._end()
                return
            except _Runaway:
                self._end()
                raise ScriptRuntimeError(f"{self.name}: runaway thread {thread.handle.name!r}: {RUNAWAY_STATEMENTS} "
                                         "statements in one control tick without sync()") from None
            except (ScriptRuntimeError, ScriptValueError) as error:
                self._end()
                raise ScriptRuntimeError(f"{self.name}: {error}") from None
        self._threads = [t for t in self._threads if t.handle.alive]

    def _end(self) -> None:
        self.finished = True
        for thread in self._threads:
            thread.handle.alive = False
            thread.run.close()
        self._threads = []

    @property
    def threads(self) -> list[str]:
        """The live threads' names (``main`` first)."""
        return [t.handle.name for t in self._threads if t.handle.alive]

    def _thread_body(self, body: n.Block, frame: _Scope) -> Generator[int, None, None]:
        try:
            yield from self._block(body, frame)
        except (_Break, _Continue):
            pass  # outside a loop: nothing to leave
        except _Return:
            pass  # a thread that returns ends

    # -- statements --------------------------------------------------------------------------------------------

    def _block(self, block: n.Block, frame: _Scope) -> Generator[int, None, None]:
        for statement in block:
            self._statements += 1
            if self._statements > RUNAWAY_STATEMENTS:
                raise _Runaway
            yield from self._statement(statement, frame)

    def _statement(self, statement: n.Statement, frame: _Scope) -> Generator[int, None, None]:
        try:
            match statement:
                case n.Assign(scope=scope, target=target, value=value):
                    if isinstance(value, n.Run):
                        result: Value = self._run_thread(value)
                    else:
                        result = yield from self._value(value, frame)
                    self._assign(scope, target, result, frame)
                case n.ExprStatement(expr=expr):
                    yield from self._value(expr, frame)
                case n.If(branches=branches, orelse=orelse):
                    for condition, body in branches:
                        if truth(self._eval(condition, frame)):
                            yield from self._block(body, frame)
                            break
                    else:
                        if orelse is not None:
                            yield from self._block(orelse, frame)
                case n.While(condition=condition, body=body):
                    while truth(self._eval(condition, frame)):
                        self._statements += 1
                        if self._statements > RUNAWAY_STATEMENTS:
                            raise _Runaway
                        try:
                            yield from self._block(body, frame)
                        except _Break:
                            break
                        except _Continue:
                            continue
                case n.Def() | n.Thread():
                    pass  # collected at compile time
                case n.Return(value=value):
                    raise _Return(None if value is None else (yield from self._value(value, frame)))
                case n.Break():
                    raise _Break
                case n.Continue():
                    raise _Continue
                case n.Halt():
                    raise _Halt
                case n.Join(handle=name, line=line):
                    handle = self._lookup(name, frame, line)
                    if not isinstance(handle, ThreadHandle):
                        raise ScriptRuntimeError(f"line {line}: join {name}: not a thread handle")
                    while handle.alive:
                        yield 1
                case n.Kill(handle=name, line=line):
                    handle = self._lookup(name, frame, line)
                    if not isinstance(handle, ThreadHandle):
                        raise ScriptRuntimeError(f"line {line}: kill {name}: not a thread handle")
                    self._kill(handle)
        except ScriptValueError as error:
            raise ScriptRuntimeError(f"line {_line_of(statement)}: {error}") from None

    def _value(self, expr: n.Expr, frame: _Scope) -> Wait:
        """An expression's value; a top-level call may block (a builtin's wait, a function using time)."""
        if isinstance(expr, n.Call):
            args = [self._eval(a, frame) for a in expr.args]
            kwargs = {k: self._eval(v, frame) for k, v in expr.kwargs}
            builtin = self._builtins.get(expr.func)
            if builtin is not None:
                result = builtin.call(args, kwargs)
                if builtin.blocking:
                    return (yield from result)
                return result
            return (yield from self._call_function(expr, args, kwargs))
        return self._eval(expr, frame)

    def _call_function(self, call: n.Call, args: list[Value], kwargs: dict[str, Value]) -> Wait:
        function = self.compiled.functions[call.func]
        if len(args) > len(function.params):
            raise ScriptValueError(f"{call.func}() takes {len(function.params)} arguments, got {len(args)}")
        frame = _Scope()
        names = [p.name for p in function.params]
        for name in kwargs:
            if name not in names:
                raise ScriptValueError(f"{call.func}() has no parameter {name!r}")
        for i, param in enumerate(function.params):
            if i < len(args):
                frame.locals[param.name] = copy_value(args[i])
            elif param.name in kwargs:
                frame.locals[param.name] = copy_value(kwargs[param.name])
            elif param.default is not None:
                frame.locals[param.name] = self._eval(param.default, _Scope())
            else:
                raise ScriptValueError(f"{call.func}(): no value for {param.name!r}")
        frame.declared_local.update(frame.locals)
        try:
            yield from self._block(function.body, frame)
        except _Return as returned:
            return returned.value
        return None

    def _run_thread(self, run: n.Run) -> ThreadHandle:
        self._numbers += 1
        handle = ThreadHandle(run.thread, self._numbers)
        body = self.compiled.threads[run.thread].body
        self._threads.append(_ScriptThread(handle, self._thread_body(body, _Scope()), self.ticks))
        return handle

    def _kill(self, handle: ThreadHandle) -> None:
        for thread in self._threads:
            if thread.handle is handle and handle.alive:
                handle.alive = False
                thread.run.close()

    def _assign(self, scope: str | None, target: n.Name | n.Index, value: Value, frame: _Scope) -> None:
        if isinstance(target, n.Index):
            base = target.base
            assert isinstance(base, n.Name)  # the parser allows name[index] only
            items = self._lookup(base.id, frame, base.line)
            if not isinstance(items, list):
                raise ScriptValueError(f"{base.id} is not a list")
            items[list_position(items, self._eval(target.index, frame))] = copy_value(value)
            return
        name = target.id
        if scope == "global":
            frame.declared_global.add(name)
        elif scope == "local":
            frame.declared_local.add(name)
        if frame.body or name in frame.declared_global or (
                name not in frame.declared_local and name not in frame.locals and name in self.globals):
            self.globals[name] = copy_value(value)
        else:
            frame.locals[name] = copy_value(value)

    def _lookup(self, name: str, frame: _Scope, line: int) -> Value:
        if name in frame.locals and name not in frame.declared_global:
            return frame.locals[name]
        if name in self.globals:
            return self.globals[name]
        raise ScriptRuntimeError(f"line {line}: name {name!r} is not defined")

    # -- expressions (no time passes) ---------------------------------------------------------------------------

    def _eval(self, expr: n.Expr, frame: _Scope) -> Value:
        match expr:
            case n.Constant(value=value):
                return value
            case n.Name(id=name, line=line):
                return self._lookup(name, frame, line)
            case n.ListLiteral(items=items):
                return [self._eval(i, frame) for i in items]
            case n.Index(base=base, index=index):
                items = self._eval(base, frame)
                if not isinstance(items, list):
                    raise ScriptValueError("only a list can be indexed")
                return items[list_position(items, self._eval(index, frame))]
            case n.Unary(op=op, operand=operand):
                value = self._eval(operand, frame)
                if op == "not":
                    return not truth(value)
                return negate(value) if op == "-" else arith("*", 1, value)
            case n.Binary(op="and", left=left, right=right):
                return truth(self._eval(left, frame)) and truth(self._eval(right, frame))
            case n.Binary(op="or", left=left, right=right):
                return truth(self._eval(left, frame)) or truth(self._eval(right, frame))
            case n.Binary(op=op, left=left, right=right):
                return operate(op, self._eval(left, frame), self._eval(right, frame))
            case n.Call(func=func, args=args, kwargs=kwargs):
                builtin = self._builtins.get(func)
                if builtin is not None and not builtin.blocking:  # the common case, without a generator
                    return builtin.call([self._eval(a, frame) for a in args],
                                        {k: self._eval(v, frame) for k, v in kwargs})
                return self._call_in_expression(expr, frame)
        raise ScriptValueError(f"cannot evaluate {expr!r}")  # pragma: no cover

    def _call_in_expression(self, call: n.Call, frame: _Scope) -> Value:
        """A call inside an expression: it must not use time (the emulator runs expressions at once)."""
        waiting = self._value(call, frame)
        try:
            next(waiting)
        except StopIteration as done:
            return done.value
        waiting.close()
        raise ScriptValueError(f"{call.func}() uses time inside an expression: the emulator's URScript subset runs "
                          "blocking calls as statements or assignments only")


def _line_of(statement: n.Statement) -> int:
    return getattr(statement, "line", 0)
