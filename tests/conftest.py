"""Shared fixtures: controllers (expensive to build; CasADi compilation is cached on disk) and a loopback
Zenoh router with an observer session for the tests that run nodes."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import LEASE_MS, fast_peer, free_port  # tests/ is on sys.path while testing

from htmpc.controller import HTMPC
from htmpc.model import RobotModel
from htmpc_stack.zconfig import loopback_endpoint, open_session, router_config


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


@pytest.fixture
def router():
    """The endpoint of a router session listening on a free loopback port."""
    endpoint = loopback_endpoint(free_port())
    session = open_session(router_config([endpoint], lease_ms=LEASE_MS, scouting_delay_ms=0))
    yield endpoint
    session.close()


@pytest.fixture
def observer(router):
    """A plain peer session for the test itself to watch and inject traffic."""
    session = open_session(fast_peer(router))
    yield session
    session.close()
