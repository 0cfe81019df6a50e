"""Watching a data source (a driver's backend, a capture system): silence and rejected data, logged sparingly.

Logic only: the caller passes the times. Silence is reported once when it starts and once when data
comes back; rejected items are counted and the 1st, 2nd, 4th, ... logged, so a flood never floods the log.
"""

from __future__ import annotations

import logging
import math


class SourceWatch:
    """Silence and rejects of one source.

    ``what`` names the source in log lines (e.g. ``"the sim backend"``), ``silent_after_s`` [s] is how long
    it may stay quiet, ``start_s`` [s, monotonic] when the watch starts counting.
    """

    def __init__(self, what: str, silent_after_s: float, start_s: float, log: logging.Logger) -> None:
        self._what = what
        self.silent_after_s = silent_after_s
        self._log = log
        self._last_s = start_s
        self._silent = False
        self._rejected = 0

    def arrived(self, now_s: float, resumed: str) -> None:
        """Data arrived at ``now_s`` [s]; ``resumed`` completes the log line if the source was silent."""
        self._last_s = now_s
        if self._silent:
            self._silent = False
            self._log.info("%s is %s again", self._what, resumed)

    def check(self, now_s: float, missing: str) -> None:
        """Report the source silent once it has had nothing for ``silent_after_s``; ``missing`` names what."""
        if not self._silent and now_s - self._last_s > self.silent_after_s:
            self._silent = True
            self._log.warning("no %s from %s for %.1f s", missing, self._what, self.silent_after_s)

    def reject(self, what: str, error: Exception) -> None:
        """An item failed validation and is not published: count it, log the 1st, 2nd, 4th, ..."""
        self._rejected += 1
        if math.log2(self._rejected).is_integer():
            self._log.warning("implausible %s not published (%d so far): %s", what, self._rejected, error)

    @property
    def silent(self) -> bool:
        """The source has been quiet for longer than ``silent_after_s``."""
        return self._silent

    @property
    def rejected(self) -> int:
        """Items rejected so far."""
        return self._rejected
