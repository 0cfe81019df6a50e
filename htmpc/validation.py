"""Small input checks shared by the library: shape and finiteness, with clear messages."""

from __future__ import annotations

import numpy as np

from htmpc.errors import InputError


def as_finite_array(value: object, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return ``value`` as a float64 array of exactly ``shape``, or raise :class:`InputError`.

    Args:
        value: anything ``np.asarray`` accepts.
        shape: the required shape.
        name: what the value is, for the error message.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: cannot be read as numbers ({exc})") from exc
    if arr.shape != shape:
        raise InputError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise InputError(f"{name}: non-finite value at index {bad}")
    return arr
