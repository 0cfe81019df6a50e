"""The recorder in a profile: the profile a run uses with or without its ``recorder`` process, and the files
that recorder wrote."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from htmpc_stack.profile import ProcessSpec, Profile, ProfileError

RECORDER = "recorder"
RECORDER_MODULE = "recordings.recorder"
RECORD_DIR_ENV = "HTMPC_RECORD_DIR"
"""Overrides the recorder's folder (its ``dir`` setting, default ``results/recordings``)."""
DEFAULT_RECORD_DIR = "results/recordings"


def recording_profile(profile: Profile, *, record: bool) -> Profile:
    """The profile to run: with a ``recorder`` process (``recordings.recorder``) in its own group right after the
    router's group (first if there is no router), so it records from the start; without any recorder if not
    ``record``. The file stays the user's: a recorder it does not declare runs with its default settings
    (:func:`node_config` ``missing_ok``), so errors still name the user's file and line."""
    recorders = {n for n, p in profile.processes.items() if p.module == RECORDER_MODULE}
    if record == bool(recorders):
        return profile
    groups = [list(group) for group in profile.groups]
    processes = dict(profile.processes)
    if record and profile.client_mode:
        raise ProfileError(f"{profile.where('processes')}: with hosts: or security:, the recorder is declared in the "
                           f"profile (a process running {RECORDER_MODULE}, on one host); declare it or pass "
                           "--no-record")
    if record:
        if RECORDER in processes:
            raise ProfileError(f"{profile.where_key('processes', RECORDER)}: a process is called {RECORDER!r} but "
                               f"does not run {RECORDER_MODULE}; rename it or pass --no-record")
        processes[RECORDER] = ProcessSpec(RECORDER, RECORDER_MODULE)
        router = next((i for i, g in enumerate(groups)
                       if any(processes[n].module == "htmpc_stack.router" for n in g)), -1)
        groups.insert(router + 1, [RECORDER])
    else:
        for name in recorders:
            del processes[name]
        groups = [[n for n in g if n not in recorders] for g in groups]
        groups = [g for g in groups if g]
    hosts = {name: dataclasses.replace(host, processes=tuple(n for n in host.processes if n in processes))
             for name, host in profile.hosts.items()}
    return dataclasses.replace(profile, groups=tuple(tuple(g) for g in groups), processes=processes, hosts=hosts)


def recording_files(profile: Profile, run_id: str) -> list[Path]:
    """The MCAP files the recorder of ``profile`` wrote for run ``run_id`` (none without a recorder)."""
    for spec in profile.processes.values():
        if spec.module == RECORDER_MODULE:
            folder = Path(os.environ.get(RECORD_DIR_ENV) or spec.settings.get("dir") or DEFAULT_RECORD_DIR)
            return sorted(folder.glob(f"{run_id}-*.mcap"), key=lambda p: int(p.stem.rpartition("-")[2]))
    return []
