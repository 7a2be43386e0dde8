"""Uploader: pre-checks, comparison, retry policy (scripted transport) and MAVSDK against the mock vehicle."""

from __future__ import annotations

import asyncio
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.mavlink.uploader import (
    MavsdkMissionTransport,
    ReadbackMismatchError,
    Tolerance,
    TransferAbortedError,
    TransportError,
    UploadPolicy,
    UploadPrecheckError,
    UploadTimeoutError,
    VehicleNackError,
    compare_items,
    from_wire,
    precheck,
    to_wire,
    upload_verified,
)
from arrt_mav.mission import ItemOptions, stations_to_items
from arrt_mav.world import load_mission

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def mission():
    return load_mission(ROOT / "missions" / "paper-small.yaml")


def items_for(mission, n=5, **opts):
    stations = np.linspace([0, 0, 0], [50, 50, 50], n)
    return stations_to_items(stations, mission.origin, ItemOptions(**opts))


class ScriptedTransport:
    """upload/download outcomes popped in order: None = succeed, an exception = raise, 'hang' = never return."""

    def __init__(self, uploads=(), downloads=(), clears=(), stored=()):
        self.uploads = list(uploads)
        self.downloads = list(downloads)
        self.clears = list(clears)
        self.stored = list(stored)
        self.calls = []

    async def upload(self, items, progress=None):
        self.calls.append("upload")
        outcome = self.uploads.pop(0) if self.uploads else None
        if outcome == "hang":
            await asyncio.sleep(3600)
        if isinstance(outcome, Exception):
            if getattr(outcome, "stored", False):
                self.stored = list(items)
            if progress and getattr(outcome, "progress", None) is not None:
                progress(outcome.progress)  # how far the transfer got, as MAVSDK reports it
            raise outcome
        self.stored = list(items)
        if progress:
            progress(1.0)

    async def download(self):
        self.calls.append("download")
        outcome = self.downloads.pop(0) if self.downloads else None
        if outcome == "hang":
            await asyncio.sleep(3600)
        if isinstance(outcome, Exception):
            raise outcome
        if callable(outcome):
            return outcome(list(self.stored))
        return list(self.stored)

    async def cancel(self):
        self.calls.append("cancel")

    async def clear(self):
        self.calls.append("clear")
        outcome = self.clears.pop(0) if self.clears else None
        if isinstance(outcome, Exception):
            raise outcome
        self.stored = []


def run(coro):
    return asyncio.run(coro)


# ------------------------------------------------------------------ pure parts


def test_wire_round_trip(mission):
    for item in items_for(mission, ardupilot_home=True, end_action="rtl") + items_for(mission, frame="local-ned"):
        back = from_wire(to_wire(item))
        if item.frame == mavlink.MAV_FRAME_LOCAL_NED:  # metres carried as int32 units of 1e-4 m
            assert dataclasses.replace(back, x=item.x, y=item.y) == item
            assert abs(back.x - item.x) <= 0.5e-4 and abs(back.y - item.y) <= 0.5e-4
        else:
            assert back == item
    local = items_for(mission, frame="local-ned")[1]
    assert to_wire(local).x == round(local.x * 1e4)


def test_precheck_catches_what_the_vehicle_refuses(mission):
    items = items_for(mission)
    with pytest.raises(UploadPrecheckError, match="limit of 3") as exc:
        precheck(items, max_items=3)
    assert exc.value.too_many
    with pytest.raises(UploadPrecheckError, match="seq"):
        precheck([dataclasses.replace(items[0], seq=1)] + items[1:], 100)
    with pytest.raises(UploadPrecheckError, match="current"):
        precheck([dataclasses.replace(i, current=0) for i in items], 100)
    with pytest.raises(UploadPrecheckError, match="current"):
        precheck([dataclasses.replace(i, current=1) for i in items], 100)
    with pytest.raises(UploadPrecheckError, match="empty"):
        precheck([], 100)
    assert len(precheck(items, 100)) == len(items)


def test_compare_tolerances(mission):
    wire = [to_wire(i) for i in items_for(mission)]
    assert compare_items(wire, wire) == []
    nudged = [dataclasses.replace(w, z=w.z + 5e-4, current=0) for w in wire]
    assert compare_items(wire, nudged) == []  # z within 1 mm; current not compared
    # lat/lon exactly: both firmwares store the int32 sent, so one unit (1e-7 deg) off is another mission
    off_by_one = [dataclasses.replace(w, x=w.x + 1) for w in wire]
    assert len(compare_items(wire, off_by_one)) == len(wire)
    assert compare_items(wire, off_by_one, Tolerance(xy_units=1)) == []
    moved = list(wire)
    moved[2] = dataclasses.replace(wire[2], y=wire[2].y + 50)
    (diff,) = compare_items(wire, moved)
    assert "item 2: y" in diff
    nan_lost = [dataclasses.replace(w, param4=0.0) for w in wire]
    assert compare_items(wire, nan_lost)
    assert "count" in compare_items(wire, wire[:-1])[0]


def test_compare_ignores_ardupilot_home_position(mission):
    wire = [to_wire(i) for i in items_for(mission, ardupilot_home=True)]
    rehomed = [dataclasses.replace(wire[0], x=wire[0].x + 999, z=wire[0].z + 3)] + wire[1:]
    assert compare_items(wire, rehomed)
    assert compare_items(wire, rehomed, Tolerance(ignore_home=True, autopilot="generic")) == []


# ------------------------------------------------------------------ retry policy

# The bare transfer: no backup download before, no restore after (tested further down).
BARE = UploadPolicy(on_failure="none", retry_delay_s=0)


def test_success_first_time_reports_progress(mission):
    seen = []
    t = ScriptedTransport()
    report = run(upload_verified(t, items_for(mission), BARE, progress=seen.append))
    assert report.attempts == 1 and t.calls == ["upload", "download"]
    assert seen[-1] == 1.0 and all(a <= b for a, b in zip(seen, seen[1:]))


def test_nack_is_not_retried_and_carries_the_code(mission):
    t = ScriptedTransport(uploads=[TransportError("TOO_MANY_MISSION_ITEMS", mavlink.MAV_MISSION_NO_SPACE)])
    with pytest.raises(VehicleNackError) as exc:
        run(upload_verified(t, items_for(mission), BARE))
    assert exc.value.mission_result == mavlink.MAV_MISSION_NO_SPACE and "NO_SPACE" in str(exc.value)
    assert t.calls == ["upload"]


def test_nack_code_from_mavsdk_result_when_ack_not_seen(mission):
    t = ScriptedTransport(uploads=[TransportError("DENIED")])
    with pytest.raises(VehicleNackError) as exc:
        run(upload_verified(t, items_for(mission)))
    assert exc.value.mission_result == mavlink.MAV_MISSION_DENIED


def test_busy_is_retried(mission):
    t = ScriptedTransport(uploads=[TransportError("BUSY"), None])
    assert run(upload_verified(t, items_for(mission), UploadPolicy(retry_delay_s=0))).attempts == 2


def test_lost_final_ack_recovered_by_readback(mission):
    lost = TransportError("TIMEOUT")
    lost.stored = True  # the vehicle got everything; only its ACK was lost
    t = ScriptedTransport(uploads=[lost])
    report = run(upload_verified(t, items_for(mission), BARE))
    assert report.recovered_by_readback and t.calls == ["upload", "download"]


def test_failed_download_is_read_again(mission):
    t = ScriptedTransport(downloads=[TransportError("TIMEOUT"), None])
    report = run(upload_verified(t, items_for(mission), BARE))
    assert t.calls == ["upload", "download", "download"] and report.attempts == 1


def test_mismatch_retried_then_reported(mission, caplog):
    def corrupt(items):
        return [dataclasses.replace(items[0], command=mavlink.MAV_CMD_NAV_LOITER_UNLIM)] + items[1:]

    t = ScriptedTransport(downloads=[corrupt] * 3)
    with pytest.raises(ReadbackMismatchError) as exc:
        run(upload_verified(t, items_for(mission), dataclasses.replace(BARE, attempts=3)))
    assert exc.value.attempts == 3 and "item 0: command" in exc.value.differences[0]
    # Each retried mismatch is logged with its differences, not only the last one raised.
    logged = [r for r in caplog.records if getattr(r, "event", None) == "readback_mismatch"]
    assert [r.fields["attempt"] for r in logged] == [1, 2, 3]
    assert "item 0: command" in logged[0].fields["differences"][0]
    t = ScriptedTransport(downloads=[corrupt])
    assert run(upload_verified(t, items_for(mission), BARE)).attempts == 2


def test_hanging_vehicle_fails_within_the_deadline(mission):
    t = ScriptedTransport(uploads=["hang"])

    async def go():
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        with pytest.raises(UploadTimeoutError):
            await upload_verified(t, items_for(mission), UploadPolicy(deadline_s=0.3))
        return loop.time() - t0

    assert run(go()) < 5.0
    assert "cancel" in t.calls


def test_precheck_failure_sends_nothing(mission):
    t = ScriptedTransport()
    with pytest.raises(UploadPrecheckError):
        run(upload_verified(t, items_for(mission, n=10), UploadPolicy(max_items=4)))
    assert t.calls == []


# ------------------------------------------------------------------ MAVSDK + mock vehicle


async def with_vehicle(autopilot, fn, faults=None):
    from mavsdk import log_subscribe
    from mavsdk.asyncio import Configuration, Mavsdk

    from arrt_mav.sim.config import MockVehicleConfig
    from arrt_mav.sim.endpoint import free_udp_port
    from arrt_mav.sim.faults import FaultSettings
    from arrt_mav.sim.vehicle import MockVehicle

    log_subscribe(lambda *a: True)  # keep MAVSDK's console quiet
    port = free_udp_port()
    vehicle = MockVehicle(MockVehicleConfig(connect_url=f"udpout://127.0.0.1:{port}", autopilot=autopilot,
                                            faults=faults or FaultSettings())).start()
    sdk = Mavsdk(Configuration.create_manual(1, 191, True))
    try:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=20.0)
        assert system is not None
        transport = MavsdkMissionTransport(system)
        try:
            return await fn(vehicle, transport)
        finally:
            transport.close()
    finally:
        sdk.destroy()
        vehicle.stop()


def stored_as_wire(vehicle):
    return [to_wire(from_wire(i)) for i in vehicle.stored_items(0)]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_mavsdk_upload_verified_against_mock(mission, autopilot):
    items = items_for(mission, n=8, ardupilot_home=autopilot == "ardupilot")
    policy = UploadPolicy(deadline_s=20, tolerance=Tolerance.for_autopilot(autopilot))

    async def go(vehicle, transport):
        report = await upload_verified(transport, items, policy)
        assert report.item_count == len(items)
        assert compare_items([to_wire(i) for i in items], stored_as_wire(vehicle)) == []

    run(with_vehicle(autopilot, go))


def test_mavsdk_nack_no_space(mission):
    from arrt_mav.sim.faults import FaultSettings

    async def go(vehicle, transport):
        with pytest.raises(VehicleNackError) as exc:
            await upload_verified(transport, items_for(mission), UploadPolicy(deadline_s=10))
        assert exc.value.mission_result == mavlink.MAV_MISSION_NO_SPACE

    run(with_vehicle("px4", go, FaultSettings(capacity=3)))


def test_mavsdk_silent_vehicle_times_out_within_deadline(mission):
    async def go(vehicle, transport):
        vehicle.silent = True
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        with pytest.raises(UploadTimeoutError):
            await upload_verified(transport, items_for(mission), UploadPolicy(deadline_s=2.0, recovery_deadline_s=1.0))
        assert loop.time() - t0 < 2.0 + 1.0 + 60.0  # ended by the deadlines, not a hang (generous: a busy machine)
        assert vehicle.stored_items(0) == ()

    run(with_vehicle("px4", go))


# ------------------------------------------------------------------ recovery and typed aborts


def test_vehicle_ended_transfer_is_its_own_error_not_a_timeout(mission):
    for result, code in (("PROTOCOL_ERROR", mavlink.MAV_MISSION_ERROR),
                         ("TRANSFER_CANCELLED", mavlink.MAV_MISSION_OPERATION_CANCELLED)):
        t = ScriptedTransport(uploads=[TransportError(result)] * 3)
        with pytest.raises(TransferAbortedError) as exc:
            run(upload_verified(t, items_for(mission), BARE))
        assert isinstance(exc.value, VehicleNackError) and exc.value.mission_result == code
        assert exc.value.attempts == 3 and t.calls.count("upload") == 3  # still retried first


def test_precheck_refuses_what_ardupilot_would(mission):
    import math

    items = items_for(mission, end_action="loiter")
    loiter = [dataclasses.replace(i, param4=math.nan) if i.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM else i
              for i in items]
    with pytest.raises(UploadPrecheckError, match="ardupilot refuses param4 = nan"):
        precheck(loiter, 100, "ardupilot")
    assert precheck(loiter, 100, "px4")
    # the items built for ArduPilot never carry it
    ap_items = items_for(mission, end_action="loiter", ardupilot_home=True)
    assert precheck(ap_items, 100, "ardupilot")


def test_failure_restores_the_previous_mission_and_reads_it_back(mission):
    previous = [to_wire(i) for i in items_for(mission, n=3)]

    def corrupt(items):
        return [dataclasses.replace(items[1], z=items[1].z + 2.0) if i == 1 else it for i, it in enumerate(items)]

    # backup download, then 3 corrupted read-backs, then the restore's read-back
    t = ScriptedTransport(stored=previous, downloads=[None, corrupt, corrupt, corrupt, None])
    with pytest.raises(ReadbackMismatchError) as exc:
        run(upload_verified(t, items_for(mission), dataclasses.replace(UploadPolicy(), retry_delay_s=0)))
    rec = exc.value.recovery
    assert rec.action == "restored" and rec.ok and rec.item_count == len(previous)
    assert "restored" in rec.text
    assert compare_items(previous, t.stored) == []
    assert t.calls[0] == "download" and t.calls[-2:] == ["upload", "download"]


def test_failure_clears_when_asked_or_when_nothing_was_there(mission):
    t = ScriptedTransport(uploads=[TransportError("DENIED")])
    with pytest.raises(VehicleNackError) as exc:
        run(upload_verified(t, items_for(mission), UploadPolicy(on_failure="clear")))
    assert exc.value.recovery.action == "cleared" and exc.value.recovery.ok and t.calls == ["upload", "clear", "download"]
    t = ScriptedTransport(uploads=[TransportError("DENIED")])  # empty vehicle: the backup is empty
    with pytest.raises(VehicleNackError) as exc:
        run(upload_verified(t, items_for(mission)))
    assert exc.value.recovery.action == "cleared" and "clear" in t.calls
    # A clear that fails is tried again within the recovery deadline ...
    t = ScriptedTransport(uploads=[TransportError("DENIED")], clears=[TransportError("TIMEOUT")])
    with pytest.raises(VehicleNackError) as exc:
        run(upload_verified(t, items_for(mission), UploadPolicy(on_failure="clear", retry_delay_s=0.01)))
    assert exc.value.recovery.action == "cleared" and t.calls == ["upload", "clear", "cancel", "clear", "download"]
    # ... and only one that fails until the deadline leaves the mission unverified.
    t = ScriptedTransport(uploads=[TransportError("DENIED")], clears=[TransportError("TIMEOUT")] * 10_000)
    with pytest.raises(VehicleNackError) as exc:
        run(upload_verified(t, items_for(mission), UploadPolicy(on_failure="clear", retry_delay_s=0.01,
                                                                 recovery_deadline_s=0.3)))
    assert exc.value.recovery.action == "failed" and not exc.value.recovery.ok
    assert "unverified" in exc.value.recovery.text and t.calls.count("clear") > 3


def test_restore_is_tried_again_until_its_share_of_the_deadline(mission):
    previous = [to_wire(i) for i in items_for(mission, n=3)]
    # the new upload is refused; the first two restores time out on a lossy link, the third gets through
    t = ScriptedTransport(stored=previous, uploads=[TransportError("DENIED"), TransportError("TIMEOUT"),
                                                    TransportError("TIMEOUT")])
    with pytest.raises(VehicleNackError) as exc:
        run(upload_verified(t, items_for(mission), UploadPolicy(retry_delay_s=0.01)))
    rec = exc.value.recovery
    assert rec.action == "restored" and rec.ok and compare_items(previous, t.stored) == []
    assert t.calls.count("upload") == 4 and "clear" not in t.calls


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_mavsdk_corrupted_readback_fails_and_restores_the_previous_mission(mission, autopilot):
    from arrt_mav.sim.faults import FaultSettings

    ap = autopilot == "ardupilot"
    previous = items_for(mission, n=3, ardupilot_home=ap)
    new = items_for(mission, n=6, ardupilot_home=ap)
    policy = UploadPolicy(deadline_s=20, retry_delay_s=0, tolerance=Tolerance.for_autopilot(autopilot))

    async def go(vehicle, transport):
        await upload_verified(transport, previous, policy)
        before = vehicle.reported_items(0)
        vehicle.update_faults(corrupt_uploads=policy.attempts)  # every attempt is stored 1 m off
        with pytest.raises(ReadbackMismatchError) as exc:
            await upload_verified(transport, new, policy)
        assert "z" in exc.value.differences[0]
        rec = exc.value.recovery
        assert rec.action == "restored" and rec.ok, rec
        after = vehicle.reported_items(0)
        assert len(after) == len(previous)
        assert compare_items(before, after, policy.tolerance) == []
        assert compare_items([to_wire(i) for i in previous], after, policy.tolerance) == []
        # and "clear" leaves nothing behind
        vehicle.update_faults(corrupt_uploads=policy.attempts)
        with pytest.raises(ReadbackMismatchError) as exc:
            await upload_verified(transport, new, dataclasses.replace(policy, on_failure="clear"))
        assert exc.value.recovery.action == "cleared"
        # MAVSDK clears an ArduPilot by uploading one placeholder item at seq 0 (home there).
        assert [i.seq for i in vehicle.stored_items(0)] == ([0] if ap else [])

    run(with_vehicle(autopilot, go))


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_mavsdk_verified_readback_differs_only_where_the_firmware_changes_items(mission, autopilot):
    import re

    ap = autopilot == "ardupilot"
    items = items_for(mission, n=8, ardupilot_home=ap)
    if not ap:  # values PX4 rewrites: the pass radius (dropped) and a negative yaw (wrapped to 0..360)
        items = [dataclasses.replace(i, param3=3.0, param4=-90.0) if i.command == mavlink.MAV_CMD_NAV_WAYPOINT
                 else i for i in items]
    policy = UploadPolicy(deadline_s=20, tolerance=Tolerance.for_autopilot(autopilot))
    # What each firmware may change, per command (seq 0 on ArduPilot: home, all of it).
    may_change = {"px4": {mavlink.MAV_CMD_NAV_WAYPOINT: {"param3", "param4"}},
                  "ardupilot": {mavlink.MAV_CMD_NAV_WAYPOINT: {"frame", "param2", "param4", "z"},
                                mavlink.MAV_CMD_NAV_TAKEOFF: {"frame", "param4", "z"},
                                mavlink.MAV_CMD_NAV_LAND: {"frame", "param4", "z"}}}[autopilot]

    async def go(vehicle, transport):
        await upload_verified(transport, items, policy)
        back = vehicle.reported_items(0)
        sent = [to_wire(i) for i in items]
        changed: dict[int, set[str]] = {}
        for d in compare_items(sent, back, Tolerance(autopilot="generic")):
            seq, name = re.match(r"item (\d+): (\w+)", d).groups()
            changed.setdefault(int(seq), set()).add(name)
        for seq, names in changed.items():
            if ap and seq == 0:
                continue
            assert names <= may_change.get(sent[seq].command, set()), (seq, names)
        if ap:  # every positional item comes back in frame 3, the NaN yaws as 0 / the land's as +1
            assert all("frame" in changed.get(s.seq, ()) for s in sent[1:])
            assert back[-1].param4 == 1.0 and back[1].param4 == 0.0
        else:
            waypoints = [s.seq for s in sent if s.command == mavlink.MAV_CMD_NAV_WAYPOINT]
            assert all(changed[s] == {"param3", "param4"} for s in waypoints)
            assert all(back[s].param4 == 270.0 and back[s].param3 == 0.0 for s in waypoints)

    run(with_vehicle(autopilot, go))


def test_a_backup_given_by_the_caller_is_not_downloaded_again(mission):
    from arrt_mav.mavlink.uploader import download_mission

    previous = [to_wire(i) for i in items_for(mission, n=3)]
    t = ScriptedTransport(stored=previous, uploads=[TransportError("DENIED"), None])
    backup = run(download_mission(t, 5.0))
    t.calls.clear()
    with pytest.raises(VehicleNackError) as exc:
        run(upload_verified(t, items_for(mission), dataclasses.replace(UploadPolicy(), attempts=1), backup=backup))
    assert t.calls == ["upload", "upload", "download"]  # no backup download; the restore and its read-back
    assert exc.value.recovery.action == "restored" and compare_items(previous, t.stored) == []


def test_timeout_before_the_last_item_uploads_again_without_a_read_back(mission):
    items = items_for(mission)  # n items: MAVSDK reports k/(n + 1) after item k
    stalled = TransportError("TIMEOUT")
    stalled.progress = 2 / (len(items) + 1)  # the vehicle never asked for the rest
    transport = ScriptedTransport(uploads=[stalled, None], stored=[to_wire(i) for i in items[:2]])
    report = run(upload_verified(transport, items, UploadPolicy(retry_delay_s=0, on_failure="none")))
    assert transport.calls == ["upload", "upload", "download"]  # no read-back of a mission it cannot hold
    assert report.attempts == 2 and not report.recovered_by_readback


def test_timeout_after_the_last_item_is_read_back_not_uploaded_again(mission):
    items = items_for(mission)
    ack_lost = TransportError("TIMEOUT")
    ack_lost.stored, ack_lost.progress = True, len(items) / (len(items) + 1)  # every item sent, the ACK lost
    transport = ScriptedTransport(uploads=[ack_lost])
    report = run(upload_verified(transport, items, UploadPolicy(retry_delay_s=0, on_failure="none")))
    assert transport.calls == ["upload", "download"] and report.recovered_by_readback


def test_every_attempt_stalled_part_way_is_a_timeout_never_accepted(mission):
    items = items_for(mission)
    stalls = []
    for _ in range(3):
        e = TransportError("TIMEOUT")
        e.progress = 0.5
        stalls.append(e)
    transport = ScriptedTransport(uploads=stalls, stored=[to_wire(i) for i in items])  # already held: still no ACCEPT
    with pytest.raises(UploadTimeoutError):
        run(upload_verified(transport, items, UploadPolicy(retry_delay_s=0, on_failure="none")))
    assert transport.calls == ["upload"] * 3


def test_exact_read_back_skips_the_field_checks_but_any_change_is_still_found(mission):
    # The float32 wire carriage alone is no difference; a changed preserved field still is, under each profile.
    wire = [to_wire(i) for i in items_for(mission)]
    carried = [dataclasses.replace(w, z=float(np.float32(w.z)), param1=float(np.float32(w.param1))) for w in wire]
    for profile in ("generic", "px4"):  # (ArduPilot never echoes a PX4-built mission unchanged)
        tol = Tolerance.for_autopilot(profile)
        assert compare_items(wire, carried, tol) == []
        moved = list(carried)
        moved[2] = dataclasses.replace(moved[2], x=moved[2].x + 50)
        assert compare_items(wire, moved, tol), profile
    huge = dataclasses.replace(wire[1], param3=1e39)  # beyond float32: checked in full, not by the fast path
    assert compare_items([huge], [huge]) == []
