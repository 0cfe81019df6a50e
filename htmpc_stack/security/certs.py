"""``htmpc-stack certs``: a certificate authority and one certificate per role of the secured bus.

Zenoh's TLS links with mutual authentication (``transport/link/tls``, :mod:`htmpc_stack.security.tls`) admit
a session only with a certificate signed by the stack's CA, and the routers' access control
(:mod:`htmpc_stack.security.acl`) grants each session what its certificate's common name (CN), its *role*, may
do. :func:`make_certs` writes, into one folder:

- ``ca.pem`` (the CA certificate, which every host needs) and ``ca.key`` (its key: it stays on the machine
  that issues certificates and is never copied to a host);
- ``<role>.pem`` / ``<role>.key`` for each role of :data:`htmpc_stack.keys.ROLES` (CN = the role; ``router``
  is a router not named after a host, reached as ``localhost`` or ``127.0.0.1``);
- ``router-<host>.pem`` / ``router-<host>.key`` for each host's router (CN ``router-<host>``, subjectAltNames
  the host's names and addresses plus ``localhost`` and ``127.0.0.1``: a client checks the router's name
  against them).

Keys are ECDSA P-256 (accepted by rustls, Zenoh's TLS), written with mode 0600; the folder gets a
``.gitignore`` of ``*`` so that no key is ever committed, wherever it is. Certificates are made with the
``cryptography`` package; nothing here talks to the network.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from htmpc_stack.keys import ROLES, ROUTER, router_role
from stackbase.errors import ConfigError

__all__ = ["CA_FILE", "CA_KEY_FILE", "DEFAULT_OUT", "ROLES", "Issued", "make_certs", "parse_host", "router_name"]

ROUTER_PREFIX = f"{ROUTER}-"
"""The CN of a host's router: ``router-<host>`` (:func:`htmpc_stack.keys.router_role`)."""
LOCAL_NAMES = ("localhost", "127.0.0.1")
"""Names every router certificate also carries, so that each host's own clients reach it on loopback."""
CA_FILE = "ca.pem"
CA_KEY_FILE = "ca.key"
DEFAULT_DAYS = 365
"""Validity of the role and router certificates [days]; rotate before they expire (docs/SECURITY.md)."""
CA_DAYS = 3650
"""Validity of a new CA [days]."""
DEFAULT_OUT = "certs"
"""The default output folder (ignored by git)."""
KEY_MODE = 0o600
_CLOCK_SKEW = datetime.timedelta(minutes=5)
"""Certificates are valid from a little before now: a host whose clock is slightly behind accepts them."""


@dataclass(frozen=True)
class Issued:
    """What :func:`make_certs` wrote: the CA certificate and each role's (and router's) certificate and key."""

    ca: Path
    ca_key: Path
    certs: Mapping[str, tuple[Path, Path]]
    """CN -> (certificate, key)."""


def router_name(host: str) -> str:
    """The router CN of ``host``; raises ConfigError for a host name that cannot be one."""
    if host is None:
        raise ConfigError("router host None: expected a host name")
    try:
        return router_role(host)
    except ValueError as error:
        raise ConfigError(f"router {error}") from None


def make_certs(out_dir: str | Path, routers: Mapping[str, Sequence[str]] | None = None, *,
               days: int = DEFAULT_DAYS, reuse_ca: bool = False, overwrite: bool = False) -> Issued:
    """Write a CA and the certificates of every role into ``out_dir`` (see the module docstring).

    ``routers``: host name -> the names and IP addresses its router is reached at (e.g. ``{"robot":
    ["robot.lab", "10.0.0.2"]}``); each gets ``router-<host>.pem``. ``reuse_ca``: sign with the ``ca.pem`` /
    ``ca.key`` already in ``out_dir`` (new role certificates under the same CA: a rotation that needs no new
    ``ca.pem`` on the hosts). Existing certificates or keys are refused unless ``overwrite``.
    Raises ConfigError naming the problem.
    """
    if not isinstance(days, int) or isinstance(days, bool) or days < 1:
        raise ConfigError(f"days: expected a whole number >= 1, got {days!r}")
    routers = dict(routers or {})
    names = {router_name(host): _alt_names(host, addresses) for host, addresses in routers.items()}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / ".gitignore").write_text("# private keys: never committed\n*\n", encoding="utf-8")
    ca_path, ca_key_path = out / CA_FILE, out / CA_KEY_FILE
    targets = [out / f"{cn}.{ext}" for cn in (*ROLES, *names) for ext in ("pem", "key")]
    if not reuse_ca:
        targets += [ca_path, ca_key_path]
    existing = [p.name for p in targets if p.exists()]
    if existing and not overwrite:
        raise ConfigError(f"{out}: {', '.join(sorted(existing))} already exist; pass overwrite (--force) to replace "
                          "them, or write into an empty folder")
    now = datetime.datetime.now(datetime.UTC)
    if reuse_ca:
        ca_cert, ca_key = _load_ca(ca_path, ca_key_path)
    else:
        ca_key = ec.generate_private_key(ec.SECP256R1())
        ca_cert = _ca_certificate(ca_key, now)
        _write_key(ca_key_path, ca_key)
        ca_path.write_bytes(ca_cert.public_bytes(serialization.Encoding.PEM))
    issued: dict[str, tuple[Path, Path]] = {}
    for cn in ROLES:
        alt = list(LOCAL_NAMES) if cn == ROUTER else [cn]
        issued[cn] = _issue(out, cn, alt, ca_cert, ca_key, now, days, server=cn == ROUTER)
    for cn, alt in names.items():
        issued[cn] = _issue(out, cn, alt, ca_cert, ca_key, now, days, server=True)
    return Issued(ca_path, ca_key_path, issued)


def _alt_names(host: str, addresses: Iterable[str]) -> list[str]:
    if isinstance(addresses, str):
        raise ConfigError(f"router {host!r}: expected a list of names and addresses, got the string {addresses!r}")
    names: list[str] = []
    for name in (*addresses, *LOCAL_NAMES):
        if not isinstance(name, str) or not name or any(ch.isspace() for ch in name):
            raise ConfigError(f"router {host!r}: {name!r} is not a host name or an IP address")
        if name not in names:
            names.append(name)
    return names


def _general_names(names: Iterable[str]) -> list[x509.GeneralName]:
    out: list[x509.GeneralName] = []
    for name in names:
        try:
            out.append(x509.IPAddress(ipaddress.ip_address(name)))
        except ValueError:
            out.append(x509.DNSName(name))
    return out


def _ca_certificate(key: ec.EllipticCurvePrivateKey, now: datetime.datetime) -> x509.Certificate:
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "htmpc-stack CA")])
    return (x509.CertificateBuilder()
            .subject_name(name).issuer_name(name).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - _CLOCK_SKEW).not_valid_after(now + datetime.timedelta(days=CA_DAYS))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .sign(key, hashes.SHA256()))


def _issue(out: Path, cn: str, alt: Sequence[str], ca_cert: x509.Certificate, ca_key: ec.EllipticCurvePrivateKey,
           now: datetime.datetime, days: int, *, server: bool) -> tuple[Path, Path]:
    """Write ``<cn>.pem`` (signed by the CA) and ``<cn>.key``; ``server``: also a TLS server (a router)."""
    key = ec.generate_private_key(ec.SECP256R1())
    usages = [ExtendedKeyUsageOID.CLIENT_AUTH, *([ExtendedKeyUsageOID.SERVER_AUTH] if server else [])]
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)]))
            .issuer_name(ca_cert.subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - _CLOCK_SKEW).not_valid_after(now + datetime.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=False, crl_sign=False,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
            .add_extension(x509.SubjectAlternativeName(_general_names(alt)), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA256()))
    cert_path, key_path = out / f"{cn}.pem", out / f"{cn}.key"
    _write_key(key_path, key)
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return cert_path, key_path


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    """Write ``key`` as unencrypted PKCS#8 PEM, readable by its owner only (created 0600, never wider)."""
    data = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())
    if path.exists():
        path.unlink()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, KEY_MODE)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(path, KEY_MODE)  # whatever the umask


def _load_ca(cert_path: Path, key_path: Path) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    if not (cert_path.exists() and key_path.exists()):
        raise ConfigError(f"reuse the CA: {cert_path} and {key_path} must both exist")
    cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
    key = serialization.load_pem_private_key(key_path.read_bytes(), password=None)
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise ConfigError(f"{key_path}: expected the ECDSA key of an htmpc-stack CA")
    public = cert.public_key()
    own = key.public_key().public_numbers()
    if not (isinstance(public, ec.EllipticCurvePublicKey) and public.public_numbers() == own):
        raise ConfigError(f"{key_path} is not the key of {cert_path}")
    return cert, key


def parse_host(text: str) -> tuple[str, list[str]]:
    """``NAME=ADDR[,ADDR...]`` (the CLI's ``--host``) -> (name, addresses), or a bare ``NAME`` -> (name, []): a
    router that listens on loopback only (its certificate names localhost and 127.0.0.1); raises ConfigError."""
    name, sep, addresses = text.partition("=")
    parts = [a.strip() for a in addresses.split(",") if a.strip()]
    if sep and not parts:
        raise ConfigError(f"--host {text!r}: expected NAME or NAME=ADDR[,ADDR...], e.g. robot=10.0.0.2,robot.lab")
    router_name(name)
    return name, parts
