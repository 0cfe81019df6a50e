"""Check a whole profile before anything starts: every process's settings and the files they name.

``python -m htmpc_stack.preflight --profile FILE`` runs each process's entry point with ``--check`` in
this one interpreter (so the heavy imports happen once), collects what each says, prints the problems
and exits 2 if there is one, else 0. The supervisor runs it first: a bad profile, node setting or mission
file is refused before any process starts, with the file and the line of the bad value.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import runpy
import sys
from dataclasses import dataclass

from htmpc_stack.profile import ProfileError, load_profile


@dataclass(frozen=True)
class Finding:
    """What the check of one process said: its exit status and its message (empty when it passed)."""

    process: str
    status: int
    message: str


def check_process(profile_path: str, name: str, module: str) -> Finding:
    """Run ``python -m module --profile profile_path --name name --check`` in this interpreter."""
    argv, err = sys.argv, io.StringIO()
    sys.argv = [module, "--profile", profile_path, "--name", name, "--check"]
    status = 0
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as exit_:
        code = exit_.code
        status = code if isinstance(code, int) else (0 if code is None else 1)
        if isinstance(code, str):
            err.write(code)
    except Exception as exc:  # an import error or a bug: report it as this process's problem
        status, message = 1, f"{name}: cannot check module {module!r}: {type(exc).__name__}: {exc}"
        return Finding(name, status, message)
    finally:
        sys.argv = argv
    return Finding(name, status, err.getvalue().strip() if status else "")


def check_profile(profile_path: str, host: str | None = None) -> list[Finding]:
    """Every process of the profile (of ``host`` only, with several hosts), checked; the findings of those that
    failed."""
    profile = load_profile(profile_path)
    profile.check_host(host)
    return [finding for group in profile.groups for name in group if profile.host_of(name) == host
            if (finding := check_process(profile_path, name, profile.process(name).module)).status]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Check a profile, its node settings and the files they name.")
    parser.add_argument("--profile", required=True, help="profile YAML file")
    parser.add_argument("--host", default=None, help="with several hosts: check this host's processes only")
    args = parser.parse_args(argv)
    try:
        failed = check_profile(args.profile, args.host)
    except ProfileError as exc:
        print(f"profile: {exc}", file=sys.stderr)
        return 2
    for finding in failed:
        print(finding.message or f"{finding.process}: check failed (exit {finding.status})", file=sys.stderr)
    return 2 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
