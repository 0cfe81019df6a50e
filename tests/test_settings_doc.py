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


def test_the_drivers_and_the_bridge_declare_every_setting_and_list_their_backends() -> None:
    """Each setting of the drivers, the bridge and their backends has its kind and doc from the spec (an undeclared
    field lists its Python annotation and no doc), and the bridge lists its backends' sections as the drivers do."""
    from stack_cli.settings import FROM_PROFILE, backend_sections  # noqa: PLC0415
    from stackbase.settings import rows  # noqa: PLC0415

    kinds = {"number", "integer", "boolean", "choice", "vector", "text", "mapping", "host", "list of text"}
    configs = node_configs()
    for module in ("drivers.ur10", "drivers.ridgeback", "mocap_bridge"):
        tables = [rows(configs[module], skip=FROM_PROFILE)]
        tables += [rows(settings, f"{name}.") for name, settings in backend_sections(configs[module])]
        for row in (row for table in tables for row in table):
            assert row["type"] in kinds and row["doc"], (module, row)
    assert [name for name, _ in backend_sections(configs["mocap_bridge"])] == ["natnet", "sim", "vrpn"]
    assert [name for name, _ in backend_sections(configs["drivers.ridgeback"])] == ["can"]
