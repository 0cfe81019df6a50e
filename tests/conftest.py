"""Shared fixtures: controllers are expensive to build (CasADi compilation is cached on disk)."""

from __future__ import annotations

import numpy as np
import pytest

from htmpc.controller import HTMPC
from htmpc.model import RobotModel


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="session")
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


@pytest.fixture(scope="session")
def htmpc_default() -> HTMPC:
    """The controller with the authors' defaults (box form, delta 0.01, MAX_ITER 1)."""
    return HTMPC()
