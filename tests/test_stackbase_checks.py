"""stackbase.checks: one wording for every configuration check, strict about types."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stackbase.checks import boolean, choice, finite_vector, integer, non_negative, number, positive
from stackbase.errors import ConfigError, StackError


def test_numbers_are_finite_reals_in_their_interval() -> None:
    assert positive("rate_hz", 125) == 125.0 and isinstance(positive("rate_hz", 125), float)
    assert positive("dt", np.float64(0.5)) == 0.5
    assert non_negative("latency_s", 0) == 0.0
    assert number("rate_hz", 10_000.0, lo=0.0, hi=10_000.0, lo_open=True) == 10_000.0
    with pytest.raises(ConfigError, match=r"^rate_hz 10000.0: expected a number in \(0, 10000\) \[Hz\]$"):
        number("rate_hz", 10_000.0, lo=0.0, hi=10_000.0, lo_open=True, hi_open=True, unit="Hz")
    with pytest.raises(ConfigError, match=r"^watchdog_s 0: expected a finite number > 0 \[s\]$"):
        positive("watchdog_s", 0, unit="s")
    with pytest.raises(ConfigError, match=r"^latency_s -1: expected a finite number >= 0$"):
        non_negative("latency_s", -1)
    with pytest.raises(ConfigError, match=r"^x 2: expected a finite number <= 1$"):
        number("x", 2, hi=1.0)
    for bad in (True, "1.0", None, math.nan, math.inf, -math.inf, [1.0]):
        with pytest.raises(ConfigError, match="expected a finite number"):
            positive("gain", bad)


def test_booleans_are_strict() -> None:
    assert boolean("lockstep", True) is True and boolean("lockstep", np.bool_(False)) is False
    for bad in ("false", "no", 0, 1, None):
        with pytest.raises(ConfigError, match=rf"^lockstep {bad!r}: expected true or false$"):
            boolean("lockstep", bad)


def test_integers_are_strict_and_bounded() -> None:
    assert integer("seed", 3, lo=0) == 3 and integer("nice", np.int64(-20), lo=-20, hi=19) == -20
    with pytest.raises(ConfigError, match=r"^nice -40: expected an integer in \[-20, 19\]$"):
        integer("nice", -40, lo=-20, hi=19)
    with pytest.raises(ConfigError, match=r"^seed 2.0: expected an integer >= 0$"):
        integer("seed", 2.0, lo=0)
    with pytest.raises(ConfigError, match=r"^n True: expected an integer <= 5$"):
        integer("n", True, hi=5)
    with pytest.raises(ConfigError, match=r"^lease_ms 0: expected an integer >= 1 \[ms\]$"):
        integer("lease_ms", 0, lo=1, unit="ms")
    with pytest.raises(ConfigError, match=r"^n '3': expected an integer$"):
        integer("n", "3")


def test_a_choice_names_the_alternatives() -> None:
    assert choice("velocity_state", "commanded", ("measured", "commanded")) == "commanded"
    with pytest.raises(ConfigError, match=r"^velocity_state 'comanded': expected one of 'measured', 'commanded'$"):
        choice("velocity_state", "comanded", ("measured", "commanded"))
    with pytest.raises(ConfigError, match="expected one of 0, 1"):
        choice("level", True, (0, 1))  # a bool is not the integer 1


def test_finite_vectors_have_their_length() -> None:
    assert finite_vector("home", [0, 1.5, np.float64(2)], 3) == (0.0, 1.5, 2.0)
    assert finite_vector("home", np.zeros(2)) == (0.0, 0.0)
    with pytest.raises(ConfigError, match=r"^home \[0, 1\]: expected 3 finite numbers \[m\]$"):
        finite_vector("home", [0, 1], 3, unit="m")
    with pytest.raises(ConfigError, match=r"nan is not one"):
        finite_vector("home", [0, math.nan], 2)
    with pytest.raises(ConfigError, match="expected a sequence of finite numbers"):
        finite_vector("home", "abc")


def test_the_error_is_the_typed_configuration_error() -> None:
    with pytest.raises(ConfigError) as caught:
        positive("rate_hz", -1)
    assert isinstance(caught.value, StackError) and isinstance(caught.value, ValueError)
