"""``htmpc-stack``: run the distributed stack from a profile (the command line above the bus plumbing).

    htmpc-stack up   [--profile sim]                start every group, run until Ctrl-C
    htmpc-stack up   --profile P --host robot       several machines: this machine's share (docs/DEPLOYMENT.md)
    htmpc-stack demo [--profile sim]                the delivery mission end to end, then a summary
    htmpc-stack demo --profile P --host operator    several machines: this one's share, then the mission's summary
    htmpc-stack demo --say "deliver to Yellow, Red, then Blue"   an instruction instead of the mission file
    htmpc-stack demo --arch both [--say ...]        HT-Arch, then ST-Arch: the ST/HT mission-time ratio
    htmpc-stack bench [--duration 120] [--control-rate 50[,100]] [--record] [--json]
                                                    state-to-command latency, overhead, deadline misses
    htmpc-stack bench --hosts [--duration 30]       the same on one host and across two (network namespaces),
                                                    open and with TLS and access control
    htmpc-stack info FILE.mcap                      channels, counts, time range, metadata, truncated?
    htmpc-stack bench-driver [--duration 30] [--steps N] [--json]
                                                    UR10 driver: rtde backend beside sim, command -> motion;
                                                    Ridgeback: CAN frames/s and bus load beside Clearpath's
    htmpc-stack check --profile P                   ask every configured device what it is; move nothing
    htmpc-stack inject --profile P EMULATOR FAULT    inject a fault into a running emulator
    htmpc-stack replay FILE [--speed X] [--start S] [--end S] [--topics a,b] [--loop] [--only state/,mocap/]
                                                    a recording's messages back on the bus (docs/REPLAY.md)
    htmpc-stack compare A B [--tol FIELD=VALUE ...] [--topics a,b]
                                                    two recordings, key by key, matched by stamp
    htmpc-stack plot FILE [--out DIR]               a recording's errors, path, solve times, misses as PNGs
    htmpc-stack say "deliver to Yellow, Red, then Blue" --profile P
                                                    an instruction to the running planner: its plan, then its
                                                    progress until done (exit 0) or refused/stopped (1)
    htmpc-stack event "ball taken" --profile P       a named event: ends a task held until it
    htmpc-stack plan pause|resume|abort --profile P  pause (the robot brakes), resume or abort the running plan
                                                    (resume also ends a driver's or the controller's hold)
    htmpc-stack profiles list | export DIR [NAME...] [--force]
                                                    the packaged profiles; editable copies of them
    htmpc-stack certs --out DIR [--host NAME=ADDR[,ADDR]]...
                                                    a CA and a certificate per role and per host's router

A profile is a file, or the bare name of a packaged one (``--profile hil``; ``htmpc-stack profiles list``). With a
profile of several ``hosts:``, every command that joins the bus says which machine it runs on (``--host NAME``,
or the environment variable ``HTMPC_HOST``).

One module per group of commands, each command a :class:`stack_cli.command.Command` (its name, help,
``add_arguments(parser)`` and ``run(args) -> int``); :mod:`stack_cli.main` registers them in order.
"""
