"""The daemon's copy of the autopilot's fence: downloaded once MAVSDK has found the autopilot, after a
fence upload the daemon sees acknowledged, and before every request.

Why before every request: nothing on the link reliably says the fence changed. PX4 and ArduPilot
acknowledge a fence upload only to the system that sent it (a GCS on another radio is not seen
here), and MISSION_CURRENT's fence_id is an optional extension field. A fence of a few dozen items
downloads on loopback in a few tens of milliseconds (docs/daemon.md), small beside planning.

Each download is turned into zones and full-height prisms (arrt_mav.vehicle_fence) and put into
the map the requests are checked and planned in; the log says what fence the daemon holds
(``vehicle_fence``) whenever it differs from the last one. Transfers are one at a time (the
autopilot runs one mission-protocol download at a time).
"""

from __future__ import annotations

import asyncio
import dataclasses
import time
from dataclasses import dataclass
from typing import Any, Protocol

from arrt_mav.mavlink.daemon_log import event
from arrt_mav.mavlink.uploader import TransportError
from arrt_mav.vehicle_fence import VehicleFence, fence_from_items, fence_prisms, fenced_mission
from arrt_mav.world import Mission, Prism


class FenceTransport(Protocol):
    async def download_fence(self) -> list[Any]:
        """The vehicle's fence items; raise TransportError on failure."""


@dataclass(frozen=True)
class FenceStatus:
    """What the last download gave: the fence and its prisms, or why there is none to plan in."""

    fence: VehicleFence | None  # None: not downloaded
    prisms: tuple[Prism, ...] = ()
    problem: str | None = None  # the fence could not be downloaded or read: requests are refused
    changed: bool = False  # differs from the fence held before


class FenceWatch:
    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.status = FenceStatus(None, problem="the vehicle's fence is not downloaded yet")
        self._items: tuple[Any, ...] | None = None
        self._lock = asyncio.Lock()

    def apply(self, mission: Mission) -> Mission:
        """The map with the held fence's prisms in it."""
        return fenced_mission(mission, self.status.prisms)

    async def refresh(self, transport: FenceTransport, mission: Mission, why: str) -> FenceStatus:
        """Download the fence and make its prisms for `mission`'s frame and bounds."""
        async with self._lock:
            t = time.monotonic()
            try:
                raw = await asyncio.wait_for(transport.download_fence(), self.timeout_s)
            except (TransportError, asyncio.TimeoutError) as exc:
                error = getattr(exc, "result", None) or f"no answer within {self.timeout_s:g} s"
                return self.download_failed(why, error)
            download_s = time.monotonic() - t
            items = tuple((int(i.seq), int(i.command), float(i.param1), int(i.x), int(i.y)) for i in raw)
            changed = items != self._items
            self._items = items
            if changed or self.status.fence is None:
                self.status = self._status(fence_from_items(raw), mission)
                event("info" if self.status.problem is None else "error", "vehicle_fence", why=why,
                      items=len(items), zones=len(self.status.fence.zones), prisms=len(self.status.prisms),
                      download_s=round(download_s, 3), fence=self.status.fence.describe(),
                      problem=self.status.problem)
            else:
                self.status = dataclasses.replace(self.status, changed=False)
                event("info", "vehicle_fence_unchanged", why=why, items=len(items), download_s=round(download_s, 3))
            return self.status

    def download_failed(self, why: str, error: str) -> FenceStatus:
        """No fresh download: the fence read before is kept (a link that fails the download fails the upload
        too, and the next request downloads it again); without one, requests are refused."""
        held = self.status.fence is not None
        if not held:
            self.status = FenceStatus(None, problem=f"the vehicle's fence could not be downloaded ({error})")
        self.status = dataclasses.replace(self.status, changed=False)
        event("warning", "vehicle_fence_download_failed", why=why, error=error,
              using="the fence downloaded before" if held else "none: requests are refused")
        return self.status

    def remake(self, mission: Mission) -> None:
        """The held fence's prisms for a new map (its frame or bounds may differ)."""
        if self.status.fence is not None:
            self.status = self._status(self.status.fence, mission)

    @staticmethod
    def _status(fence: VehicleFence, mission: Mission) -> FenceStatus:
        if not fence.ok:
            return FenceStatus(fence, problem="the vehicle's " + fence.describe(), changed=True)
        try:
            prisms, problems = fence_prisms(fence, mission)
        except Exception as exc:  # noqa: BLE001 - a fence that breaks the conversion refuses requests, never the daemon
            return FenceStatus(fence, problem=f"the vehicle's fence cannot be converted: {type(exc).__name__}: {exc}",
                               changed=True)
        if problems:
            return FenceStatus(fence, problem="the vehicle's fence cannot be placed in the map: " + "; ".join(problems),
                               changed=True)
        return FenceStatus(fence, prisms, changed=True)
