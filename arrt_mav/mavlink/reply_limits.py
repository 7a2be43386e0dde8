"""Bounds on what the daemon says back to senders it refuses, and on repeated log lines.

Any sender may flood the daemon with requests it must refuse (bad goals, forged MISSION_COUNTs,
retransmissions of a running request). Each refusal is a COMMAND_ACK (or MISSION_ACK) and 1-3
STATUSTEXTs, and on UDP they reach every GCS on the link; unbounded, a flood at 100 Hz puts
~100 foreign refusals a second on a legitimate ground station. So:

* :class:`ReplyLimiter`: refusal replies pass a token bucket per sender (system id, component
  id) and one shared by all senders (a forger may rotate its ids). A reply over either is not
  sent and is counted; the sender's next reply that passes says in its STATUSTEXT how many were
  left out ("3 similar replies not sent"). Replies to accepted requests and job outcomes are
  never limited: they are bounded by the one job at a time.
* :class:`LogCoalescer`: a log event repeated within ``interval_s`` under the same key is
  written once, and the next line (or the flush after the interval) carries ``repeated`` = how
  many were folded into it.

Sans-IO: the caller passes the clock.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field
from typing import Any, Hashable

#: Refusal replies a sender may get: this many at once, then this many a second.
PER_SENDER_BURST = 5
PER_SENDER_RATE_HZ = 2.0
#: ... and all senders together.
ALL_SENDERS_BURST = 20
ALL_SENDERS_RATE_HZ = 10.0
MAX_TRACKED_SENDERS = 256  # the least recently heard are forgotten (a full bucket again)


@dataclass
class TokenBucket:
    burst: float
    rate_hz: float
    tokens: float = -1.0  # -1: full (set on first use)
    last_s: float = 0.0

    def take(self, now_s: float) -> bool:
        if self.tokens < 0:
            self.tokens, self.last_s = self.burst, now_s
        self.tokens = min(self.burst, self.tokens + max(0.0, now_s - self.last_s) * self.rate_hz)
        self.last_s = now_s
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


@dataclass
class ReplyLimiter:
    per_sender_burst: float = PER_SENDER_BURST
    per_sender_rate_hz: float = PER_SENDER_RATE_HZ
    all_burst: float = ALL_SENDERS_BURST
    all_rate_hz: float = ALL_SENDERS_RATE_HZ
    suppressed_total: int = 0
    _buckets: collections.OrderedDict = field(default_factory=collections.OrderedDict)
    _suppressed: collections.Counter = field(default_factory=collections.Counter)  # since the sender's last reply
    _all: TokenBucket | None = None

    def allow(self, sender: tuple[int, int], now_s: float) -> tuple[bool, int]:
        """(send this reply?, how many of this sender's replies were left out before it)."""
        bucket = self._buckets.pop(sender, None) or TokenBucket(self.per_sender_burst, self.per_sender_rate_hz)
        self._buckets[sender] = bucket  # most recent last
        if len(self._buckets) > MAX_TRACKED_SENDERS:
            self._buckets.popitem(last=False)
        if self._all is None:
            self._all = TokenBucket(self.all_burst, self.all_rate_hz)
        if not bucket.take(now_s) or not self._all.take(now_s):
            self._suppressed[sender] += 1
            self.suppressed_total += 1
            return False, 0
        return True, self._suppressed.pop(sender, 0)


class LogCoalescer:
    """Folds repeats of a log event (same key) within `interval_s` into one line with a count."""

    def __init__(self, interval_s: float = 5.0) -> None:
        self.interval_s = interval_s
        self._last_line_s: dict[Hashable, float] = {}
        self._folded: dict[Hashable, tuple[int, str, str, dict]] = {}  # key -> (count, level, name, last fields)

    def offer(self, key: Hashable, level: str, name: str, fields: dict, now_s: float) -> list[tuple[str, str, dict]]:
        """The lines to write now for this event: itself (with ``repeated`` if some were folded), or none."""
        last = self._last_line_s.get(key)
        if last is not None and now_s - last < self.interval_s:
            count = self._folded.get(key, (0,))[0]
            self._folded[key] = (count + 1, level, name, fields)
            return []
        self._last_line_s[key] = now_s
        folded = self._folded.pop(key, None)
        if len(self._last_line_s) > 4 * MAX_TRACKED_SENDERS:
            self._last_line_s = {k: t for k, t in self._last_line_s.items() if now_s - t < self.interval_s}
        return [(level, name, {**fields, "repeated": folded[0]} if folded else fields)]

    def flush(self, now_s: float) -> list[tuple[str, str, dict[str, Any]]]:
        """The folded repeats whose interval is over, one line each (call from a periodic tick)."""
        out = []
        for key, (count, level, name, fields) in list(self._folded.items()):
            if now_s - self._last_line_s.get(key, -1e18) >= self.interval_s:
                del self._folded[key]
                self._last_line_s[key] = now_s
                out.append((level, name, {**fields, "repeated": count}))
        return out
