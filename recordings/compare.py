"""Compare two recordings key by key (``htmpc-stack compare A B``).

Per key (Foxglove's ``/foxglove/`` channels left out), the messages of A and B are matched by ``stamp_ns``:
the k-th message stamped s in A with the k-th stamped s in B (a key may carry several messages of one
instant). Each matched pair is flattened into fields (nested structs dotted, arrays indexed:
``qd[2]``, ``tasks[0].reference.points[0][1]``); ``type``, ``stamp_ns`` (the match) and ``seq`` (a
publisher's count, not data) are left out. For each numeric field: the largest absolute difference and the
RMS difference over the pairs. Other fields (strings, null, booleans, array lengths) must be equal; each
pair that differs counts as a mismatch of that field.

The comparison fails (:attr:`Comparison.ok` False) if a key is in one recording only, if a message has no
match (unmatched counts; with ``overlap`` only those stamped inside the stamp range both recordings cover
on that key; with ``stamps`` only the messages stamped in that range are compared at all), if a field's
largest difference exceeds its tolerance, or on any non-numeric mismatch. The tolerance of a field is
:data:`DEFAULT_TOLERANCE` unless a ``--tol PATTERN=VALUE`` matches it: ``PATTERN`` is an fnmatch pattern
of the field path, where a bare name also covers its elements (``qd`` covers ``qd[0]`` ... ``qd[5]``),
optionally preceded by a key (full or relative to the robot root) and ``:``
(``cmd/base/twist:vx=1e-6``). The last matching ``--tol`` wins.
"""

from __future__ import annotations

import fnmatch
import json
import math
from collections import defaultdict
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from htmpc_stack.keys import PREFIX
from recordings.source import RecordingUnreadableError, iter_recorded, read_summary

DEFAULT_TOLERANCE = 1e-9
"""Largest absolute difference allowed for a numeric field unless a tolerance says otherwise."""
SKIPPED_FIELDS = ("type", "stamp_ns", "seq")


@dataclass(frozen=True)
class Tolerance:
    key: str | None
    pattern: str
    value: float

    def matches(self, key: str, path: str) -> bool:
        if self.key is not None and not (key == self.key or key.endswith(f"/{self.key}")):
            return False
        return (path == self.pattern or fnmatch.fnmatchcase(path, self.pattern) or path.startswith(f"{self.pattern}[")
                or path.startswith(f"{self.pattern}."))


def parse_tolerances(items: Iterable[str]) -> list[Tolerance]:
    """``FIELD=VALUE`` or ``KEY:FIELD=VALUE`` strings as tolerances; ValueError names a bad one."""
    result = []
    for item in items:
        target, sep, number = item.rpartition("=")
        try:
            value = float(number)
        except ValueError:
            value = math.nan
        if not sep or not target or math.isnan(value) or value < 0:
            raise ValueError(f"--tol {item!r}: expected FIELD=VALUE with VALUE >= 0 (inf ignores the field)")
        key, colon, pattern = target.rpartition(":")
        result.append(Tolerance(key.strip("/") if colon else None, pattern, value))
    return result


def parse_stamp_range(text: str | None) -> tuple[int | None, int | None] | None:
    """``FROM:TO`` [ns] (either side may be empty) as a range; None for None; ValueError names a bad one."""
    if text is None:
        return None
    lo, sep, hi = text.partition(":")
    try:
        if not sep:
            raise ValueError
        result = (int(lo) if lo.strip() else None, int(hi) if hi.strip() else None)
    except ValueError:
        raise ValueError(f"--stamps {text!r}: expected FROM:TO in ns, e.g. 0:5000000000 or :5000000000") from None
    return result


def flatten(obj: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(path, leaf) pairs of a decoded JSON message; an array also yields its length as ``path.len``
    (``#len`` suffix) so that arrays of different lengths differ."""
    if isinstance(obj, dict):
        for name, value in obj.items():
            if not prefix and name in SKIPPED_FIELDS:
                continue
            yield from flatten(value, f"{prefix}.{name}" if prefix else name)
    elif isinstance(obj, list):
        yield f"{prefix}#len", ("len", len(obj))
        for i, value in enumerate(obj):
            yield from flatten(value, f"{prefix}[{i}]")
    else:
        yield prefix, obj


def _numeric(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@dataclass
class FieldDiff:
    """One field of one key: numeric differences over the matched pairs, or mismatches."""

    path: str
    tolerance: float
    pairs: int = 0
    max_abs: float = 0.0
    sum_sq: float = 0.0
    mismatches: int = 0
    example: str | None = None

    @property
    def rms(self) -> float:
        return math.sqrt(self.sum_sq / self.pairs) if self.pairs else 0.0

    @property
    def ok(self) -> bool:
        return self.mismatches == 0 and self.max_abs <= self.tolerance


@dataclass
class KeyDiff:
    """One key: messages in A and B, matched pairs, unmatched counts and the field differences."""

    key: str
    in_a: int = 0
    in_b: int = 0
    matched: int = 0
    unmatched_a: int = 0
    unmatched_b: int = 0
    outside_overlap: int = 0
    fields: dict[str, FieldDiff] = field(default_factory=dict)
    missing_in: str | None = None
    """"A" or "B" if the key is in one recording only."""

    @property
    def failures(self) -> list[str]:
        out = []
        if self.missing_in is not None:
            out.append(f"missing in {self.missing_in}")
        if self.unmatched_a or self.unmatched_b:
            out.append(f"unmatched messages (A {self.unmatched_a}, B {self.unmatched_b})")
        for f in self.fields.values():
            if f.mismatches:
                out.append(f"{f.path}: {f.mismatches} mismatches ({f.example})")
            elif f.max_abs > f.tolerance:
                out.append(f"{f.path}: max |diff| {f.max_abs:.3g} > tolerance {f.tolerance:g}")
        return out

    @property
    def ok(self) -> bool:
        return not self.failures


@dataclass
class Comparison:
    a: str
    b: str
    keys: dict[str, KeyDiff] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(k.ok for k in self.keys.values())

    def to_json(self) -> dict[str, Any]:
        return {
            "a": self.a, "b": self.b, "ok": self.ok,
            "keys": {key: {"in_a": d.in_a, "in_b": d.in_b, "matched": d.matched, "unmatched_a": d.unmatched_a,
                           "unmatched_b": d.unmatched_b, "outside_overlap": d.outside_overlap,
                           "missing_in": d.missing_in, "failures": d.failures,
                           "fields": {f.path: {"max_abs": f.max_abs, "rms": f.rms, "tolerance": f.tolerance,
                                               "mismatches": f.mismatches} for f in d.fields.values()}}
                     for key, d in self.keys.items()},
        }


def _by_stamp(path: str | Path, topics: Sequence[str],
              stamps: tuple[int | None, int | None] | None = None) -> dict[str, dict[tuple[int, int], Any]]:
    """Per key, the decoded JSON of each message by (stamp_ns, occurrence of that stamp), within ``stamps``."""
    out: dict[str, dict[tuple[int, int], Any]] = defaultdict(dict)
    seen: dict[tuple[str, int], int] = defaultdict(int)
    for m in iter_recorded(path, topics):
        try:
            obj = json.loads(m.data)
            stamp = obj["stamp_ns"] if isinstance(obj, dict) else None
        except (ValueError, KeyError):
            stamp = None
        if not isinstance(stamp, int):
            raise RecordingUnreadableError(f"{path}: a message on {m.topic} is not a stack message with a stamp_ns")
        if stamps is not None and ((stamps[0] is not None and stamp < stamps[0])
                                   or (stamps[1] is not None and stamp > stamps[1])):
            continue
        k = seen[(m.topic, stamp)]
        seen[(m.topic, stamp)] += 1
        out[m.topic][(stamp, k)] = obj
    return out


def _resolve(topics: Sequence[str] | None, available: Iterable[str]) -> list[str] | None:
    if topics is None:
        return None
    available = list(available)
    robots = {t.split("/")[2] for t in available if t.startswith(f"{PREFIX}/") and t.count("/") >= 3}
    out = []
    for t in topics:
        if t.startswith(f"{PREFIX}/"):
            out.append(t)
        else:
            out.extend(f"{PREFIX}/{robot}/{t.strip('/')}" for robot in sorted(robots))
    return out


def compare_recordings(a: str | Path, b: str | Path, *, tolerances: Sequence[Tolerance] = (),
                       topics: Sequence[str] | None = None, overlap: bool = False,
                       stamps: tuple[int | None, int | None] | None = None) -> Comparison:
    """Compare recordings ``a`` and ``b`` (see the module docstring). ``topics``: keys (full, or relative to
    the robot root) to compare; a key named there but in neither recording is reported missing in both.
    ``stamps``: only messages stamped within (from, to) [ns], inclusive, None for an open side.
    Raises RecordingUnreadableError for an unreadable file."""
    sa, sb = read_summary(a), read_summary(b)
    wanted = _resolve(topics, [*sa.channels, *sb.channels])
    keys_a = set(sa.channels) if wanted is None else set(sa.channels) & set(wanted)
    keys_b = set(sb.channels) if wanted is None else set(sb.channels) & set(wanted)
    result = Comparison(str(a), str(b))
    if wanted is not None:
        for key in sorted(set(wanted) - keys_a - keys_b):
            result.keys[key] = KeyDiff(key, missing_in="A and B")
    common = sorted(keys_a & keys_b)
    data_a, data_b = _by_stamp(a, common, stamps), _by_stamp(b, common, stamps)
    for key in sorted(keys_a - keys_b):
        result.keys[key] = KeyDiff(key, in_a=sa.counts.get(key, 0), missing_in="B")
    for key in sorted(keys_b - keys_a):
        result.keys[key] = KeyDiff(key, in_b=sb.counts.get(key, 0), missing_in="A")
    for key in common:
        ma, mb = data_a.get(key, {}), data_b.get(key, {})
        diff = KeyDiff(key, in_a=len(ma), in_b=len(mb))
        result.keys[key] = diff
        only_a, only_b = set(ma) - set(mb), set(mb) - set(ma)
        if overlap and ma and mb:
            lo = max(min(s for s, _ in ma), min(s for s, _ in mb))
            hi = min(max(s for s, _ in ma), max(s for s, _ in mb))
            outside = {m for m in only_a | only_b if not lo <= m[0] <= hi}
            diff.outside_overlap = len(outside)
            only_a, only_b = only_a - outside, only_b - outside
        diff.unmatched_a, diff.unmatched_b = len(only_a), len(only_b)
        for match in sorted(set(ma) & set(mb)):
            diff.matched += 1
            _compare_pair(diff, key, ma[match], mb[match], tolerances)
    result.keys = dict(sorted(result.keys.items()))
    return result


def _tolerance(key: str, path: str, tolerances: Sequence[Tolerance]) -> float:
    value = DEFAULT_TOLERANCE
    for tol in tolerances:
        if tol.matches(key, path):
            value = tol.value
    return value


def _compare_pair(diff: KeyDiff, key: str, a: Any, b: Any, tolerances: Sequence[Tolerance]) -> None:
    fa, fb = dict(flatten(a)), dict(flatten(b))
    for path in sorted(set(fa) | set(fb), key=lambda p: (p.count("["), p)):
        if path.endswith("#len") and fa.get(path) == fb.get(path):
            continue
        name = path.removesuffix("#len")
        f = diff.fields.get(name)
        if f is None:
            f = diff.fields[name] = FieldDiff(name, _tolerance(key, name, tolerances))
        va, vb = fa.get(path), fb.get(path)
        if path.endswith("#len") or not (_numeric(va) and _numeric(vb)):
            if va != vb:
                f.mismatches += 1
                if f.example is None:
                    what = "length " if path.endswith("#len") else ""
                    la = va[1] if isinstance(va, tuple) else va
                    lb = vb[1] if isinstance(vb, tuple) else vb
                    f.example = f"{what}{la!r} vs {lb!r}"
            continue
        d = abs(float(va) - float(vb))  # type: ignore[arg-type]  # both numeric, checked above
        f.pairs += 1
        f.sum_sq += d * d
        f.max_abs = max(f.max_abs, d)


def format_table(report: Comparison) -> list[str]:
    """The comparison as a table for people: one block per key, one line per field, then the verdict."""
    lines = [f"A: {report.a}", f"B: {report.b}", ""]
    header = f"{'key / field':<52} {'A':>7} {'B':>7} {'matched':>8} {'unm. A':>7} {'unm. B':>7} "\
             f"{'max |diff|':>11} {'rms':>10} {'tol':>8}  ok"
    lines += [header, "-" * len(header)]
    for key, d in report.keys.items():
        label = key.split("/", 3)[3] if key.startswith(f"{PREFIX}/") and key.count("/") >= 3 else key
        note = f"  missing in {d.missing_in}" if d.missing_in else ""
        status = "ok" if d.ok else "FAIL"
        lines.append(f"{label:<52} {d.in_a:>7} {d.in_b:>7} {d.matched:>8} {d.unmatched_a:>7} {d.unmatched_b:>7} "
                     f"{'':>11} {'':>10} {'':>8}  {status}{note}")
        for f in d.fields.values():
            if not f.pairs and not f.mismatches:
                continue
            mark = "ok" if f.ok else "FAIL"
            maxd = f"{f.mismatches} diff" if f.mismatches else f"{f.max_abs:.3g}"
            lines.append(f"  {f.path:<50} {'':>7} {'':>7} {'':>8} {'':>7} {'':>7} {maxd:>11} {f.rms:>10.3g} "
                         f"{f.tolerance:>8.2g}  {mark}")
    lines.append("")
    failures = [(key, failure) for key, d in report.keys.items() for failure in d.failures]
    if failures:
        lines.append(f"DIFFERENT: {len(failures)} problem{'s' if len(failures) > 1 else ''}")
        lines += [f"  {key}: {failure}" for key, failure in failures]
    else:
        lines.append(f"SAME within tolerances ({len(report.keys)} keys)")
    return lines
