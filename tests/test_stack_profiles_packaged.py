"""The packaged profiles (htmpc_stack/profiles/, package data): found by bare name, a path is a file, an unknown
name is a configuration error listing them; ``htmpc-stack profiles export DIR`` writes editable copies."""

from __future__ import annotations

from pathlib import Path

import pytest

from htmpc_stack.profile import derive_profile, load_profile
from htmpc_stack.profiles import export_profiles, find_profile, packaged_names, packaged_profile
from stack_cli.main import main
from stackbase.errors import ConfigError

SHIPPED = {"sim", "lockstep", "hil", "hil-arm", "hil-base", "hil-hosts", "hardware"}


def test_the_stack_ships_its_profiles_as_package_data() -> None:
    assert set(packaged_names()) == SHIPPED
    assert packaged_profile("lockstep").parent.parent.name == "htmpc_stack"


def test_a_bare_name_is_the_packaged_profile_and_a_path_is_the_file(tmp_path: Path, monkeypatch) -> None:
    assert find_profile("lockstep") == packaged_profile("lockstep")
    assert load_profile("lockstep").path == packaged_profile("lockstep")
    mine = tmp_path / "lockstep.yaml"
    mine.write_text(packaged_profile("sim").read_text())
    monkeypatch.chdir(tmp_path)
    assert find_profile("lockstep.yaml") == Path("lockstep.yaml")  # a path, even in the current folder
    assert find_profile("lockstep") == packaged_profile("lockstep")  # a bare name, even beside a file
    assert find_profile(str(mine)) == mine
    derived = derive_profile("lockstep", tmp_path / "derived.yaml", router="tcp/127.0.0.1:1")
    assert derived.router == "tcp/127.0.0.1:1" and derived.process("simplant").settings == {"lockstep": True}


def test_an_unknown_name_or_a_missing_file_is_a_configuration_error_listing_the_packaged_names() -> None:
    with pytest.raises(ConfigError, match="no packaged profile 'lokstep'; the packaged profiles: hardware, hil,"):
        find_profile("lokstep")
    with pytest.raises(ConfigError, match=r"no profile file 'profiles/sim.yaml'; the packaged profile of that "
                                          r"name is --profile sim .*lockstep"):
        load_profile("profiles/sim.yaml")  # the checkout's path before the profiles were package data


def test_the_cli_takes_a_name_and_reports_an_unknown_one(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["check", "--profile", "nosuch"])
    assert exit_.value.code == 2
    assert "no packaged profile 'nosuch'; the packaged profiles: hardware" in capsys.readouterr().err


def test_profiles_export_writes_copies_refuses_to_overwrite_and_prints_what_it_wrote(tmp_path: Path,
                                                                                     capsys) -> None:
    out = tmp_path / "mine"
    assert main(["profiles", "export", str(out)]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(Path(p).name for p in printed) == sorted(f"{n}.yaml" for n in SHIPPED)
    assert (out / "sim.yaml").read_bytes() == packaged_profile("sim").read_bytes()
    (out / "sim.yaml").write_text("edited")
    assert main(["profiles", "export", str(out), "sim", "lockstep"]) == 2
    err = capsys.readouterr().err
    assert "2 files would be overwritten" in err and "nothing written (--force replaces them)" in err
    assert (out / "sim.yaml").read_text() == "edited"
    assert main(["profiles", "export", str(out), "sim", "--force"]) == 0
    assert capsys.readouterr().out.split() == [str(out / "sim.yaml")]
    assert (out / "sim.yaml").read_bytes() == packaged_profile("sim").read_bytes()
    with pytest.raises(ConfigError, match="no packaged profile 'nosuch'"):
        export_profiles(tmp_path / "other", names=["nosuch"])
    assert not (tmp_path / "other").exists()


def test_profiles_list_names_each_with_its_description(capsys) -> None:
    assert main(["profiles", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == sorted(SHIPPED)
    assert all(len(line.split()) > 2 for line in lines), lines
