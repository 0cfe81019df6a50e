"""Compile CasADi functions to C once and cache the shared libraries on disk.

Compiled C evaluates a level's QP data several times faster than CasADi's interpreted virtual machine
(``-O2``: about 10 % faster than ``-O1`` on the condensed level functions, measured with ``htmpc bench``'s
trajectory). Libraries are cached by a hash of their C source and flags, so a process pays the compiler only
the first time a problem structure is seen. Without a C compiler the interpreted functions are used.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

log = logging.getLogger(__name__)


def default_cache_dir() -> Path:
    return Path.home() / ".cache" / "htmpc"


@dataclass(frozen=True)
class CodegenSettings:
    """``enabled``: compile with ``compiler`` into ``cache_dir``; otherwise interpret."""

    enabled: bool = True
    cache_dir: Path = field(default_factory=default_cache_dir)
    compiler: str = "cc"
    flags: tuple[str, ...] = ("-O2", "-fPIC", "-shared")


def compile_functions(functions: list[ca.Function], settings: CodegenSettings) -> list[ca.Function]:
    """Compiled equivalents of ``functions`` (same signatures), or the originals if not possible."""
    compiler = shutil.which(settings.compiler) if settings.enabled else None
    if compiler is None:
        if settings.enabled:
            log.warning("no C compiler %r found: CasADi functions run interpreted (slower)", settings.compiler)
        return functions
    settings.cache_dir.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(max_workers=max(1, min(len(functions), os.cpu_count() or 1))) as pool:
        return list(pool.map(lambda f: _compile_one(f, compiler, settings), functions))


def _compile_one(fn: ca.Function, compiler: str, settings: CodegenSettings) -> ca.Function:
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / f"{fn.name()}.c"
        gen = ca.CodeGenerator(source.name, {"with_header": False})
        gen.add(fn)
        gen.generate(tmp + os.sep)
        code = source.read_bytes()
        digest = hashlib.sha256(code + " ".join(settings.flags).encode()).hexdigest()[:16]
        target = settings.cache_dir / f"{fn.name()}-{digest}.so"
        if not target.exists():
            log.info("compiling %s (%d kB of C), cached as %s", fn.name(), len(code) // 1024, target.name)
            partial = Path(tmp) / target.name
            try:
                subprocess.run(
                    [compiler, *settings.flags, str(source), "-o", str(partial)],
                    check=True, capture_output=True, text=True,
                )
            except subprocess.CalledProcessError as exc:
                log.warning("compiling %s failed, running it interpreted: %s", fn.name(), exc.stderr[-500:])
                return fn
            shutil.move(str(partial), target)  # atomic within one file system, safe for concurrent processes
    return ca.external(fn.name(), str(target))


class BufferedFunction:
    """Zero-copy evaluation of a CasADi function into preallocated numpy outputs.

    ``evaluate(*args)`` copies the inputs into the bound buffers and returns the output arrays, which
    are overwritten by the next call (copy what you keep).
    """

    def __init__(self, fn: ca.Function) -> None:
        self.fn = fn
        self._buffer, self._eval = fn.buffer()
        self.inputs = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.outputs = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        # CasADi's type stubs lag its API: set_arg/set_res take a buffer without a size.
        for i, arr in enumerate(self.inputs):
            self._buffer.set_arg(i, memoryview(arr))  # type: ignore[call-arg, arg-type]
        for i, arr in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(arr))  # type: ignore[call-arg, arg-type]

    def evaluate(self, *args: np.ndarray) -> list[np.ndarray]:
        for dst, src in zip(self.inputs, args, strict=True):
            dst[:] = src
        self._eval()
        return self.outputs
