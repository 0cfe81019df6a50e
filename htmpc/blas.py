"""One BLAS thread for the controller's process.

The controller's dense linear algebra is small (the condensed QP: 90 x 90 Cholesky, 198 x 90 products), far
below what pays for OpenBLAS's worker threads: on a loaded 2-core machine waking them costs more than the
work (measured with ``htmpc bench``: DAQP's QP time 0.8 ms with one thread, 6.3 ms with the default). The
thread count of every OpenBLAS loaded in the process (numpy's and scipy's) is set through its own
``*_set_num_threads`` entry point, as threadpoolctl does, so it works after numpy was imported.
"""

from __future__ import annotations

import ctypes
import logging

log = logging.getLogger(__name__)

_SETTERS = ("openblas_set_num_threads", "openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
            "scipy_openblas_set_num_threads64_")


def _loaded_openblas() -> list[str]:
    try:
        with open("/proc/self/maps") as maps:
            return sorted({line.split()[-1] for line in maps if "openblas" in line.lower() and "/" in line})
    except OSError:  # not Linux: leave the BLAS as it is
        return []


def limit_openblas_threads(threads: int = 1) -> int:
    """Set every loaded OpenBLAS to ``threads`` threads; returns how many libraries were set."""
    count = 0
    for path in _loaded_openblas():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter(ctypes.c_int(threads))
                count += 1
                break
    log.debug("OpenBLAS threads set to %d in %d libraries", threads, count)
    return count
