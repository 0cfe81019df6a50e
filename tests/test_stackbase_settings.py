"""stackbase.settings: a frozen dataclass of settings validates itself from its fields' declarations."""

from __future__ import annotations

import pickle
from dataclasses import dataclass, field

import pytest

from stackbase.checks import Boolean, Choice, Integer, Items, Number, OrNone, Text, Vector
from stackbase.errors import ConfigError, SettingError
from stackbase.settings import Group, Settings, entries, markdown_table, rows, setting


@dataclass(frozen=True, kw_only=True)
class Link(Settings):
    """A device link."""

    host: str = setting(Text(), "127.0.0.1", "the device's address")
    port: int = setting(Integer(lo=1, hi=65535), 30004, "its port")
    watchdog_s: float = setting(Number(lo=0.008, unit="s"), 0.1, "stop without a command within this")


@dataclass(frozen=True, kw_only=True)
class Node(Settings):
    rate_hz: float = setting(Number(lo=0.0, hi=10_000.0, lo_open=True, hi_open=True, unit="Hz"), doc="loop rate")
    mode: str = setting(Choice(("speed", "servo")), "speed", "how commands reach the arm")
    lockstep: bool = setting(Boolean(), False, "simulated time")
    home: tuple[float, ...] = setting(Vector(3, unit="rad"), (0.0, 0.0, 0.0), "home pose")
    prepare: tuple[str, ...] = setting(Items(Choice(("ee", "base")), min_len=1), ("ee",), "kinds")
    limit_m_s: float | None = setting(OrNone(Number(lo=0.0, lo_open=True, unit="m/s")), None, "speed bound")
    link: Link = setting(Group(Link), factory=Link, doc="the device link")
    scratch: object = field(default=None)  # not a setting: neither checked nor listed

    def _check(self) -> None:
        if self.lockstep and self.mode == "servo":
            raise SettingError("mode", f"{self.mode!r}: lockstep needs 'speed'")


@dataclass(frozen=True, kw_only=True)
class Fast(Node):
    rate_hz: float = 500.0  # a redeclared default keeps the kind and the doc


def test_values_are_checked_and_normalised_from_the_declarations() -> None:
    node = Node(rate_hz=100, home=[1, 2, 3], prepare=["base", "ee"], link={"port": 1})
    assert node.rate_hz == 100.0 and isinstance(node.rate_hz, float)
    assert node.home == (1.0, 2.0, 3.0) and node.prepare == ("base", "ee") and node.link == Link(port=1)


@pytest.mark.parametrize(("settings", "path", "text"), [
    ({"rate_hz": 0}, ("rate_hz",), r"^rate_hz 0: expected a number in \(0, 10000\) \[Hz\]$"),
    ({"rate_hz": 1, "mode": "fast"}, ("mode",), r"^mode 'fast': expected one of 'speed', 'servo'$"),
    ({"rate_hz": 1, "lockstep": "no"}, ("lockstep",), r"^lockstep 'no': expected true or false$"),
    ({"rate_hz": 1, "home": [0, 1]}, ("home",), r"^home \[0, 1\]: expected 3 finite numbers \[rad\]$"),
    ({"rate_hz": 1, "prepare": ["ee", "arm"]}, ("prepare", 1), r"^prepare\[1\] 'arm': expected one of"),
    ({"rate_hz": 1, "limit_m_s": 0}, ("limit_m_s",), r"^limit_m_s 0: expected null or a finite number > 0 \[m/s\]$"),
    ({"rate_hz": 1, "link": {"watchdog_s": 0.001}}, ("link", "watchdog_s"),
     r"^link.watchdog_s 0.001: expected a finite number >= 0.008 \[s\]$"),
    ({"rate_hz": 1, "link": {"prot": 1}}, ("link", "prot"), r"^link.prot is not a setting of link; valid: host, port"),
    ({"rate_hz": 1, "lockstep": True, "mode": "servo"}, ("mode",), r"^mode 'servo': lockstep needs 'speed'$"),
])
def test_an_error_names_the_failing_setting_in_its_path(settings: dict, path: tuple, text: str) -> None:
    with pytest.raises(SettingError, match=text) as caught:
        Node(**settings)
    assert caught.value.path == path and isinstance(caught.value, ConfigError)
    assert pickle.loads(pickle.dumps(caught.value)).path == path


def test_a_dotted_name_is_a_path() -> None:
    with pytest.raises(SettingError) as caught:
        Number(lo=1.0).parse("rtde.port_s", 0)
    assert caught.value.path == ("rtde", "port_s") and str(caught.value).startswith("rtde.port_s 0: expected")


def test_a_redeclared_default_keeps_its_kind_and_doc() -> None:
    assert Fast().rate_hz == 500.0
    with pytest.raises(SettingError, match="rate_hz -1"):
        Fast(rate_hz=-1)
    assert [e.doc for e in entries(Fast) if e.name == "rate_hz"] == ["loop rate"]
    assert "scratch" not in [e.name for e in entries(Fast)]


def test_the_listing_shows_every_setting_with_the_nested_groups() -> None:
    table = {row["name"]: row for row in rows(Node)}
    assert table["rate_hz"] == dict(name="rate_hz", type="number", unit="Hz", default="(required)",
                                    bounds="(0, 10000)", doc="loop rate")
    assert table["prepare"]["default"] == "[ee]" and table["limit_m_s"]["default"] == "null"
    assert table["link.watchdog_s"]["bounds"] == ">= 0.008" and table["mode"]["bounds"] == "speed | servo"
    assert "| `link.port` | integer |  | 30004 | [1, 65535] | its port |" in markdown_table(Node)


def test_kinds_give_their_json_schema() -> None:
    assert Number(lo=0.0, hi=1.0, hi_open=True).json_schema() == {"type": "number", "minimum": 0.0,
                                                                  "exclusiveMaximum": 1.0}
    assert Items(Integer(lo=0), 1, 2).json_schema() == {"type": "array", "items": {"type": "integer", "minimum": 0},
                                                        "minItems": 1, "maxItems": 2}
