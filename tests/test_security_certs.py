"""``htmpc-stack certs`` (htmpc_stack/security/certs.py): a CA and one certificate per role and per host's router."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from htmpc_stack.keys import ROLES
from htmpc_stack.security.certs import make_certs, parse_host
from stack_cli.main import main
from stackbase.errors import ConfigError


def _cert(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_every_role_gets_a_certificate_signed_by_the_ca_with_its_role_as_common_name(tmp_path: Path) -> None:
    issued = make_certs(tmp_path, {"robot": ["10.0.0.2", "robot.lab"]})
    ca = _cert(issued.ca)
    assert set(issued.certs) == {*ROLES, "router-robot"}
    for cn, (cert_path, key_path) in issued.certs.items():
        cert = _cert(cert_path)
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == cn
        cert.verify_directly_issued_by(ca)
        assert stat.S_IMODE(key_path.stat().st_mode) == 0o600
        usages = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert ExtendedKeyUsageOID.CLIENT_AUTH in usages
        assert (ExtendedKeyUsageOID.SERVER_AUTH in usages) == cn.startswith("router")
    assert stat.S_IMODE(issued.ca_key.stat().st_mode) == 0o600
    sans = _cert(issued.certs["router-robot"][0]).extensions.get_extension_for_class(x509.SubjectAlternativeName)
    assert [str(n) for n in sans.value.get_values_for_type(x509.DNSName)] == ["robot.lab", "localhost"]
    assert sorted(str(ip) for ip in sans.value.get_values_for_type(x509.IPAddress)) == ["10.0.0.2", "127.0.0.1"]
    assert (tmp_path / ".gitignore").read_text().splitlines()[-1] == "*"  # never committed, wherever it is


def test_existing_keys_are_refused_and_a_rotation_can_keep_the_ca(tmp_path: Path) -> None:
    first = make_certs(tmp_path)
    with pytest.raises(ConfigError, match="already exist"):
        make_certs(tmp_path)
    ca_before, driver_before = first.ca.read_bytes(), first.certs["driver"][0].read_bytes()
    rotated = make_certs(tmp_path, reuse_ca=True, overwrite=True)
    assert rotated.ca.read_bytes() == ca_before  # the hosts keep their ca.pem
    assert rotated.certs["driver"][0].read_bytes() != driver_before
    _cert(rotated.certs["driver"][0]).verify_directly_issued_by(_cert(rotated.ca))


@pytest.mark.parametrize("text", ["robot=", "robot= ,", "Robot=10.0.0.2", "1robot=10.0.0.2", "Compute"])
def test_host_options_are_checked(text: str) -> None:
    with pytest.raises(ConfigError):
        parse_host(text)
    assert parse_host("robot=10.0.0.2, robot.lab") == ("robot", ["10.0.0.2", "robot.lab"])
    assert parse_host("compute") == ("compute", [])  # a router on loopback only: localhost and 127.0.0.1


def test_the_cli_writes_the_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "certs"
    assert main(["certs", "--out", str(out), "--host", "robot=10.0.0.2", "--days", "30"]) == 0
    assert (out / "router-robot.pem").is_file() and (out / "operator.key").is_file()
    assert "never copy it to a host" in capsys.readouterr().out
    assert main(["certs", "--out", str(out)]) == 2  # refuses to overwrite
    assert "already exist" in capsys.readouterr().err
