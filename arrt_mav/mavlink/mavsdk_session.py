"""The daemon's private MAVSDK: one Mavsdk instance on a loopback link, the autopilot system it
found, and MissionRaw on it, which can be built again without restarting the daemon.

MAVSDK decides once per system what the autopilot can do (from its AUTOPILOT_VERSION): a wrong
answer that ever reached it (a frame claiming no MISSION_INT support, an autopilot that restarted
with other firmware) would fail every later transfer with ``INT_MESSAGES_NOT_SUPPORTED``. The
session is itself a mission transport (:class:`~arrt_mav.mavlink.uploader.MissionTransport`):
when MAVSDK answers with one of :data:`STALE_VIEW_RESULTS` it destroys the Mavsdk instance and
its link, opens new ones, finds the autopilot again (which then answers for itself) and runs the
call once more.
"""

from __future__ import annotations

import asyncio
from typing import Any, Callable, Sequence

from arrt_mav.mavlink.daemon_log import event
from arrt_mav.mavlink.links import Frame, Link, LinkSpec, UdpInLink, companion_configuration
from arrt_mav.mavlink.uploader import MavsdkMissionTransport, ProgressFn, TransportError, WireItem

#: MAVSDK results that say its view of the autopilot is wrong, not that the vehicle refused:
#: both PX4 and ArduPilot speak MISSION_INT.
STALE_VIEW_RESULTS = frozenset({"INT_MESSAGES_NOT_SUPPORTED"})
#: How long a rebuilt session waits for MAVSDK to find the autopilot again (it heartbeats at 1 Hz).
REDISCOVER_TIMEOUT_S = 10.0
#: MAVSDK's wait for each mission-transfer reply before it resends (its default is 0.5 s). An
#: autopilot re-requests a lost item every 0.25-1 s; at 0.5 s a link losing 40 % each way ran out
#: of MAVSDK's retries in 13 of 20 uploads of 10 items, at 1 s in 6 of 20 (same seed, mock vehicle).
MAVSDK_TIMEOUT_S = 1.0


def set_mavsdk_timeout(sdk: Any, timeout_s: float) -> bool:
    """Mavsdk::set_timeout_s, which the Python binding (4.1) has in its C library but does not wrap;
    False (and MAVSDK's default kept) when this binding lacks it."""
    import ctypes

    inner = getattr(sdk, "_mavsdk", sdk)
    lib, handle = getattr(inner, "_lib", None), getattr(inner, "_handle", None)
    setter = getattr(lib, "mavsdk_set_timeout_s", None)
    if setter is None or handle is None:
        return False
    setter.argtypes = [ctypes.c_void_p, ctypes.c_double]
    setter.restype = None
    setter(handle, float(timeout_s))
    return True


class MavsdkSession:
    """Mavsdk + its private link + MissionRaw of the autopilot (see the module docstring)."""

    def __init__(self, system_id: int, component_id: int, on_frame: Callable[[Link, Frame], Any],
                 mission_acks: Callable[[], list[int]]) -> None:
        self.system_id = system_id
        self.component_id = component_id
        self._on_frame = on_frame
        self._mission_acks = mission_acks
        self.link: UdpInLink | None = None
        self._sdk: Any = None
        self._mission_raw: MavsdkMissionTransport | None = None
        self._found = asyncio.Event()
        self._finder: asyncio.Task | None = None
        self.rebuilds = 0

    @property
    def ready(self) -> bool:
        """MAVSDK has found the autopilot (uploads can run)."""
        return self._mission_raw is not None

    async def open(self) -> None:
        from mavsdk.asyncio import ForwardingOption, Mavsdk

        # Pinned to MAVSDK's socket: another local sender must not reach the autopilot unsigned.
        self.link = UdpInLink("mavsdk", LinkSpec("udpin", "127.0.0.1", 0), self._on_frame, first_peer_only=True)
        await self.link.open()
        self._sdk = Mavsdk(companion_configuration(self.system_id, self.component_id))
        if not set_mavsdk_timeout(self._sdk, MAVSDK_TIMEOUT_S):
            event("warning", "mavsdk_timeout_not_set", timeout_s=MAVSDK_TIMEOUT_S)
        await self._sdk.add_any_connection(f"udpout://127.0.0.1:{self.link.local_port}", ForwardingOption.OFF)
        self._found.clear()
        self._finder = asyncio.create_task(self._find_autopilot())

    async def _find_autopilot(self) -> None:
        system = None
        while system is None:
            system = await self._sdk.first_autopilot(timeout_s=1.0)
        self._mission_raw = MavsdkMissionTransport(system, self._mission_acks)
        self._found.set()
        # Only the pinned autopilot of our system id reaches MAVSDK (the daemon reports another one).
        event("info", "autopilot_system", sysid=await system.get_system_id())

    def close(self) -> None:
        if self._finder is not None:
            self._finder.cancel()
            self._finder = None
        if self._mission_raw is not None:
            self._mission_raw.close()
            self._mission_raw = None
        if self._sdk is not None:
            self._sdk.destroy()
            self._sdk = None
        if self.link is not None:
            self.link.close()
            self.link = None

    async def rebuild(self, why: str) -> bool:
        """A new Mavsdk that learns the autopilot afresh; True once it found it again."""
        self.rebuilds += 1
        event("warning", "mavsdk_rebuilt", why=why, rebuilds=self.rebuilds)
        self.close()
        await self.open()
        try:
            await asyncio.wait_for(self._found.wait(), REDISCOVER_TIMEOUT_S)
        except asyncio.TimeoutError:
            return False
        return True

    # ------------------------------------------------ MissionTransport, healing a stale view once

    async def _call(self, name: str, *args: Any) -> Any:
        for attempt in (1, 2):
            if self._mission_raw is None:
                raise TransportError("NO_SYSTEM")
            try:
                return await getattr(self._mission_raw, name)(*args)
            except TransportError as exc:
                if exc.result not in STALE_VIEW_RESULTS or attempt == 2 or not await self.rebuild(exc.result):
                    raise

    async def upload(self, items: Sequence[WireItem], progress: ProgressFn | None = None) -> None:
        await self._call("upload", items, progress)

    async def download(self) -> list[Any]:
        return await self._call("download")

    async def download_fence(self) -> list[Any]:
        return await self._call("download_fence")

    async def wait_ready(self) -> None:
        """Until MAVSDK has found the autopilot."""
        await self._found.wait()

    async def clear(self) -> None:
        await self._call("clear")

    async def set_current(self, seq: int) -> None:
        await self._call("set_current", seq)

    async def cancel(self) -> None:
        if self._mission_raw is not None:
            await self._mission_raw.cancel()
