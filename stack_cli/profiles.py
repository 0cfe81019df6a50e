"""``htmpc-stack profiles``: the packaged profiles (``list``) and editable copies of them (``export DIR``)."""

from __future__ import annotations

import argparse

from htmpc_stack.profiles import export_profiles, packaged_names, packaged_profile

HELP = "list the packaged profiles, or export editable copies of them (profiles export DIR)"


def _summary(name: str) -> str:
    """The first comment line of the packaged profile ``name`` (its description), or ''."""
    for line in packaged_profile(name).read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
        if line.strip():
            break
    return ""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="profiles_command", required=True)
    sub.add_parser("list", help="the packaged profiles' names and what each runs")
    export = sub.add_parser("export", help="write editable copies of the packaged profiles into DIR",
                            description="Write editable copies of the packaged profiles into DIR (created); "
                                        "use one with --profile DIR/NAME.yaml.")
    export.add_argument("directory", metavar="DIR")
    export.add_argument("names", nargs="*", metavar="NAME", help="only these profiles (default: all)")
    export.add_argument("--force", action="store_true", help="replace files that exist")


def run(args: argparse.Namespace) -> int:
    """Print the names (``list``) or export and print each file written; a ConfigError (an unknown name, a file
    in the way) goes to the caller, which reports it (exit 2)."""
    if args.profiles_command == "list":
        names = packaged_names()
        width = max(len(name) for name in names)
        for name in names:
            print(f"{name:<{width}}  {_summary(name)}")
        return 0
    for path in export_profiles(args.directory, force=args.force, names=args.names or None):
        print(path)
    return 0
