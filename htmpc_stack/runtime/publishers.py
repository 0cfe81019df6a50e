"""Who publishes on a key: the publisher ids seen, their sequence numbers, and the evidence of a second source.

Logic only (times passed in): :class:`htmpc_stack.node.Latest` feeds it each valid message's key, publisher id
(the Zenoh attachment every :class:`~htmpc_stack.node.Publisher` sends) and ``seq``.

Two kinds of evidence that a key of the stack, which has one publisher, is fed by two sources:

- **Two live ids**: a message from one id while another id published on the key within ``SOURCE_OVERLAP_S``.
  A restarted node takes longer than that to publish again (a process start, its imports, the supervisor's
  back-off), so a replacement is not a conflict; a stray or hostile session publishing beside the node is.
- **One id, two streams**: a publisher numbers its messages 0, 1, 2, ... (``seq``), so the messages of one id
  strictly increase. An interleaving of two streams under a copied id breaks that at every switch from the
  stream ahead to the one behind; an intruder that repeats the publisher's current ``seq`` with its own content
  breaks it too (the same ``seq`` with another payload; the very same message again is a duplicate, not a
  second source: a tool that re-sends until it is heard). ``REGRESSIONS_FOR_CONFLICT`` regressions within
  ``REGRESSION_WINDOW_S`` are a conflict: one alone is not (a sample delivered out of order while Zenoh changes
  a route, or an anonymous tool that starts a new stream at 0 right after the previous one ended).

A conflict stays *live* for ``CONFLICT_MEMORY_S`` after its newest evidence (:meth:`PublisherTracker.conflict`):
while both sources go on, the evidence keeps coming. The older report, :attr:`PublisherTracker.switches` (a
message from another id than the previous message's while that id is still seen, i.e. two ids alternating),
is counted as before for the NodeStatus.
"""

from __future__ import annotations

from dataclasses import dataclass

PUBLISHER_FORGET_S = 2.0
"""A publisher id not seen on a key for this long is forgotten (its node stopped or was restarted) [s]."""
SOURCE_OVERLAP_S = 0.5
"""A message from a new id while another id published on the key within this is a second live source [s]."""
REGRESSION_WINDOW_S = 0.5
"""Sequence regressions of one id count together within this [s]."""
REGRESSIONS_FOR_CONFLICT = 2
"""This many regressions of one id within ``REGRESSION_WINDOW_S`` are two streams under one id."""
CONFLICT_MEMORY_S = 2.0
"""A conflict is reported for this long after its newest evidence [s]."""


@dataclass(frozen=True)
class Observation:
    """What one message told: ``switch`` (another id than the previous message's, still live: the old report),
    ``evidence`` (the words of a new piece of evidence of a second source, or None)."""

    switch: bool = False
    evidence: str | None = None


@dataclass
class _Id:
    last_s: float
    last_seq: int
    last_fingerprint: int | None
    regressions: list[float]


class PublisherTracker:
    """The publishers of the keys one subscription receives (see the module docstring); not thread-safe (the
    caller holds its lock)."""

    def __init__(self) -> None:
        self._seen: dict[str, dict[str, _Id]] = {}  # key -> publisher id -> its record
        self._current: dict[str, str] = {}  # key -> the id of the newest message
        self._switches = 0
        self._evidence = 0
        self._conflict: tuple[float, str] | None = None  # (time [s], words) of the newest evidence

    @property
    def switches(self) -> int:
        """Messages from another id than the previous message's on their key, while that id is still seen."""
        return self._switches

    @property
    def evidence(self) -> int:
        """Pieces of evidence of a second source so far (each a message that showed one)."""
        return self._evidence

    def publishers(self, key: str, now_s: float) -> tuple[str, ...]:
        """The ids seen on ``key`` within ``PUBLISHER_FORGET_S`` of ``now_s`` [s]."""
        return tuple(pid for pid, rec in self._seen.get(key, {}).items() if now_s - rec.last_s <= PUBLISHER_FORGET_S)

    def conflict(self, now_s: float) -> str | None:
        """The newest evidence of a second source if it is no older than ``CONFLICT_MEMORY_S``, else None."""
        if self._conflict is None or now_s - self._conflict[0] > CONFLICT_MEMORY_S:
            return None
        return self._conflict[1]

    def observe(self, key: str, publisher: str, seq: int, now_s: float, fingerprint: int | None = None) -> Observation:
        """A valid message on ``key`` from ``publisher`` numbered ``seq`` arrived at ``now_s`` [s, monotonic];
        ``fingerprint``: a hash of its payload, telling a duplicate (the same message again) from another message
        under the same ``seq``."""
        seen = self._seen.setdefault(key, {})
        for pid in [pid for pid, rec in seen.items() if now_s - rec.last_s > PUBLISHER_FORGET_S]:
            del seen[pid]
        previous = self._current.get(key)
        record = seen.get(publisher)
        returning = record is not None
        evidence = None
        others = sorted(pid for pid, rec in seen.items() if pid != publisher and now_s - rec.last_s <= SOURCE_OVERLAP_S)
        if others:
            ids = ", ".join(sorted([publisher, *others]))
            evidence = f"{len(others) + 1} ids publish {key} at once ({ids}); a key of the stack has one publisher"
        if record is None:
            seen[publisher] = _Id(now_s, seq, fingerprint, [])
        else:
            back = seq < record.last_seq or (seq == record.last_seq and fingerprint != record.last_fingerprint)
            if back and now_s - record.last_s <= SOURCE_OVERLAP_S:
                record.regressions = [t for t in record.regressions if now_s - t <= REGRESSION_WINDOW_S] + [now_s]
                if len(record.regressions) >= REGRESSIONS_FOR_CONFLICT and evidence is None:
                    evidence = (f"two sources share the publisher id {publisher} on {key}: its seq went back from "
                                f"{record.last_seq} to {seq} ({len(record.regressions)} times within "
                                f"{REGRESSION_WINDOW_S:g} s); one publisher numbers its messages in order")
            record.last_s, record.last_seq, record.last_fingerprint = now_s, seq, fingerprint
        self._current[key] = publisher
        if evidence is not None:
            self._evidence += 1
            self._conflict = (now_s, evidence)
        switch = previous is not None and previous != publisher and returning
        if switch:
            self._switches += 1
        return Observation(switch, evidence)
