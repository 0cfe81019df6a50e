"""Zenoh's TLS configuration block (``transport/link/tls``) from a certificate folder, for a listener and a client.

Every link of the secured bus is TLS with mutual authentication: each side shows a certificate signed by the
stack's CA (``htmpc-stack certs``), and a router's access control reads the client's role from its
certificate's common name. The keys (zenoh 1.x, ``DEFAULT_CONFIG.json5`` of eclipse-zenoh/zenoh at 98fc881,
lines 694-717): ``root_ca_certificate``, ``enable_mtls``, ``listen_certificate`` / ``listen_private_key`` (a
listener: the routers), ``connect_certificate`` / ``connect_private_key`` (a client, and a router that connects
to another), ``verify_name_on_connect`` (the router's certificate must name the host the client dialled: its
subjectAltNames) and ``close_link_on_expiration`` (a link is closed when the other side's certificate expires).

Interface: :meth:`TlsFiles.of` (the CA, the certificate and the key of one CN in a folder, checked) and
:func:`tls_block` (the dict to put at ``transport/link/tls``); :func:`tls_endpoint` writes ``tls/<host>:<port>``.
Sessions are still opened by :mod:`htmpc_stack.zconfig` only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from htmpc_stack.security.certs import CA_FILE
from mm_description.errors import ConfigError

TLS_BLOCK_PATH = ("transport", "link", "tls")
"""Where :func:`tls_block` goes in a Zenoh configuration document."""


@dataclass(frozen=True)
class TlsFiles:
    """The files one session needs: the CA certificate, its own certificate and its private key."""

    ca: Path
    cert: Path
    key: Path

    @classmethod
    def of(cls, certs_dir: str | Path, cn: str) -> TlsFiles:
        """``ca.pem``, ``<cn>.pem`` and ``<cn>.key`` in ``certs_dir`` (as ``htmpc-stack certs`` writes them);
        raises ConfigError naming the missing files."""
        folder = Path(certs_dir).resolve()
        files = cls(folder / CA_FILE, folder / f"{cn}.pem", folder / f"{cn}.key")
        missing = [str(p) for p in (files.ca, files.cert, files.key) if not p.is_file()]
        if missing:
            raise ConfigError(f"TLS for {cn!r}: missing {', '.join(missing)} (htmpc-stack certs --out {folder})")
        return files


def tls_block(files: TlsFiles, *, listen: bool = False, connect: bool = True) -> dict[str, object]:
    """The ``transport/link/tls`` block of a session with mutual authentication: ``listen`` (a router's listener
    presents ``files.cert`` and asks each client for its certificate), ``connect`` (the session presents
    ``files.cert`` when it connects: every client, and a router that connects to another)."""
    if not (listen or connect):
        raise ConfigError("tls_block: a session listens, connects or both")
    block: dict[str, object] = {
        "root_ca_certificate": str(files.ca),
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "close_link_on_expiration": True,
    }
    if listen:
        block["listen_certificate"] = str(files.cert)
        block["listen_private_key"] = str(files.key)
    if connect:
        block["connect_certificate"] = str(files.cert)
        block["connect_private_key"] = str(files.key)
    return block


def tls_endpoint(host: str, port: int) -> str:
    """``tls/<host>:<port>``: ``host`` must be a name or address in the router certificate's subjectAltNames."""
    if not isinstance(port, int) or not 0 <= port <= 65535:
        raise ConfigError(f"tls endpoint port {port!r}: expected 0-65535")
    return f"tls/{host}:{port}"
