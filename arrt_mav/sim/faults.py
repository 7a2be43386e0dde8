"""Link and vehicle fault injection for the mock vehicle.

:class:`FaultSettings` is a frozen value: packet drop / duplicate probabilities and a
fixed delay, for incoming and outgoing packets separately, plus the mission-protocol
faults (a forced ``MAV_MISSION_*`` result, a capacity) and ``silent``.

:class:`LinkFaults` applies the link part to one packet at a time and says when (and
how many times) it is to be delivered. Its random draws come from seeded
``numpy.random.Generator`` streams, one per (direction, MAVLink message id): telemetry
and heartbeats therefore never shift the fault pattern the mission protocol sees,
and as that protocol runs in lockstep, a given seed gives the same drops to the same
mission messages from run to run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arrt_mav.mavlink.mission_protocol import MISSION_RESULTS

INCOMING = 0
OUTGOING = 1


def _check_probability(name: str, value: float) -> None:
    if not (0.0 <= value <= 1.0):
        raise ValueError(f"{name} must be a probability in [0, 1], got {value}")


def _check_delay(name: str, value: float) -> None:
    if not (value >= 0.0 and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number of seconds >= 0, got {value}")


@dataclass(frozen=True)
class FaultSettings:
    """What goes wrong, on purpose. The defaults are a perfect link and vehicle.

    ``drop_*``/``duplicate_*`` are per-packet probabilities (a packet not dropped is
    duplicated with ``duplicate_*``), ``delay_*_s`` a fixed latency in seconds; ``in``
    is what the vehicle receives, ``out`` what it sends. ``forced_result`` answers
    mission uploads with that ``MAV_MISSION_*`` result after
    ``forced_result_after_items`` items (0: at the ``MISSION_COUNT``). ``capacity`` is
    the most items a mission list may hold (more -> ``MAV_MISSION_NO_SPACE``).
    ``silent`` makes the vehicle send nothing at all (it still listens).
    ``corrupt_uploads``: the next that many accepted mission uploads are stored with item 1
    (item 0 if there is one item) 1 m higher than sent -- a vehicle that acknowledges one
    mission and holds another, for testing the read-back check and the restore after it.
    """

    seed: int = 0
    drop_in: float = 0.0
    drop_out: float = 0.0
    duplicate_in: float = 0.0
    duplicate_out: float = 0.0
    delay_in_s: float = 0.0
    delay_out_s: float = 0.0
    forced_result: int | None = None
    forced_result_after_items: int = 0
    capacity: int = 1000
    silent: bool = False
    corrupt_uploads: int = 0

    def __post_init__(self) -> None:
        for name in ("drop_in", "drop_out", "duplicate_in", "duplicate_out"):
            _check_probability(name, getattr(self, name))
        for name in ("delay_in_s", "delay_out_s"):
            _check_delay(name, getattr(self, name))
        if self.forced_result is not None and self.forced_result not in MISSION_RESULTS:
            raise ValueError(
                f"forced_result must be a MAV_MISSION_RESULT value {sorted(MISSION_RESULTS)}, "
                f"got {self.forced_result}")
        if self.forced_result_after_items < 0:
            raise ValueError(
                f"forced_result_after_items must be >= 0, got {self.forced_result_after_items}")
        if self.corrupt_uploads < 0:
            raise ValueError(f"corrupt_uploads must be >= 0, got {self.corrupt_uploads}")
        if self.capacity < 0:
            raise ValueError(f"capacity must be >= 0 items, got {self.capacity}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")

    @property
    def lossy(self) -> bool:
        return any((self.drop_in, self.drop_out, self.duplicate_in, self.duplicate_out,
                    self.delay_in_s, self.delay_out_s))


@dataclass
class LinkStats:
    received: int = 0
    sent: int = 0
    dropped_in: int = 0
    dropped_out: int = 0
    duplicated_in: int = 0
    duplicated_out: int = 0
    suppressed_silent: int = 0


class LinkFaults:
    """Decides the fate of each packet: ``deliveries(direction, msgid, now_s)``."""

    def __init__(self, settings: FaultSettings) -> None:
        self._settings = settings
        self._streams: dict[tuple[int, int], np.random.Generator] = {}
        self.stats = LinkStats()

    @property
    def settings(self) -> FaultSettings:
        return self._settings

    @settings.setter
    def settings(self, settings: FaultSettings) -> None:
        if settings.seed != self._settings.seed:
            self._streams.clear()
        self._settings = settings

    def _stream(self, direction: int, msgid: int) -> np.random.Generator:
        key = (direction, msgid)
        rng = self._streams.get(key)
        if rng is None:
            rng = np.random.default_rng([self._settings.seed, direction, msgid])
            self._streams[key] = rng
        return rng

    def deliveries(self, direction: int, msgid: int, now_s: float) -> list[float]:
        """Times at which the packet is to be delivered: [] dropped, two entries duplicated."""
        s = self._settings
        if direction == OUTGOING:
            if s.silent:
                self.stats.suppressed_silent += 1
                return []
            drop, dup, delay = s.drop_out, s.duplicate_out, s.delay_out_s
        else:
            drop, dup, delay = s.drop_in, s.duplicate_in, s.delay_in_s
        copies = 1
        if drop > 0.0 or dup > 0.0:
            u_drop, u_dup = self._stream(direction, msgid).random(2)
            if u_drop < drop:
                if direction == OUTGOING:
                    self.stats.dropped_out += 1
                else:
                    self.stats.dropped_in += 1
                return []
            if u_dup < dup:
                copies = 2
                if direction == OUTGOING:
                    self.stats.duplicated_out += 1
                else:
                    self.stats.duplicated_in += 1
        if direction == OUTGOING:
            self.stats.sent += copies
        else:
            self.stats.received += copies
        return [now_s + delay] * copies
