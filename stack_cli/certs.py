"""``certs``: a CA and one certificate per role and per host's router (TLS, mutual authentication, access)."""

from __future__ import annotations

import argparse

from stack_cli.command import Command
from stackbase.argtypes import COUNT


def add_certs_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="certs", help="output folder (certs/, ignored by git); keys are written 0600")
    p.add_argument("--host", action="append", default=[], metavar="NAME[=ADDR,...]",
                   help="a host's router: its certificate router-NAME carries these names and addresses "
                        "(and localhost, 127.0.0.1; a bare NAME: a router on loopback only); repeat per host")
    p.add_argument("--days", type=COUNT, default=365, help="validity of the role and router certificates (365)")
    p.add_argument("--reuse-ca", action="store_true",
                   help="sign with the ca.pem/ca.key already in --out (a rotation of the role certificates)")
    p.add_argument("--force", action="store_true", help="replace existing certificates and keys")


def cmd_certs(args: argparse.Namespace) -> int:
    """``htmpc-stack certs``: a CA and one certificate per role (and per host's router) into ``--out``."""
    from htmpc_stack.security.certs import make_certs, parse_host  # noqa: PLC0415  (cryptography, only here)

    routers = dict(parse_host(text) for text in args.host)
    issued = make_certs(args.out, routers, days=args.days, reuse_ca=args.reuse_ca, overwrite=args.force)
    print(f"CA: {issued.ca} (its key {issued.ca_key} stays here: never copy it to a host)")
    for cn, (cert, key) in issued.certs.items():
        print(f"  {cn:<20} {cert}  {key} (0600)")
    print("copy ca.pem and each host's role certificates and keys to it (docs/SECURITY.md); nothing here is "
          "committed")
    return 0


CERTS = Command("certs", "make a CA and one certificate per role (driver, controller, planner, operator, recorder, "
                "mocap, plant, router) and per host's router, for TLS with mutual authentication and access control",
                add_certs_arguments, cmd_certs)
