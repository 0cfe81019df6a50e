"""``htmpc-stack settings``: every node's settings from their declarations; docs/SETTINGS.md is its output."""

from __future__ import annotations

import argparse
from pathlib import Path

from htmpc_stack.profiles import packaged_names, packaged_profile
from stack_cli.settings import NODES, markdown, node_configs, run

DOC = Path(__file__).resolve().parents[1] / "docs" / "SETTINGS.md"


def test_the_checked_in_settings_doc_is_the_generated_one() -> None:
    assert DOC.read_text() == markdown(), "docs/SETTINGS.md is out of date: run `make settings-doc`"


def test_every_node_of_the_shipped_profiles_has_its_table(capsys) -> None:
    modules = {line.split("module:")[1].strip() for name in packaged_names()
               for line in packaged_profile(name).read_text().splitlines() if "module:" in line}
    assert {"simplant.node", "htmpc.node", "planner.node"} <= modules
    assert modules - {"htmpc_stack.router"} <= {module for module, _, _ in NODES}
    assert run(argparse.Namespace(node="simplant.node", markdown=False)) == 0
    out = capsys.readouterr().out
    assert "timestep_s" in out and "physics step" in out and "> 0" in out and "htmpc.node" not in out
    assert set(node_configs()) == {module for module, _, _ in NODES}


def test_htmpc_stack_settings_is_a_command(capsys) -> None:
    from stack_cli.main import main  # noqa: PLC0415

    assert main(["settings", "planner.node"]) == 0
    assert "on_plant_restart" in capsys.readouterr().out
    assert main(["settings", "nothing"]) == 2
    assert "known: htmpc.node" in capsys.readouterr().err
