"""The daemon's MAVLink links: MAVSDK's companion component and conversions between its
MavlinkDirect messages (name + JSON fields) and pymavlink message objects."""

from __future__ import annotations

import json
import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

COMPONENT_ID = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191


def companion_configuration(system_id: int) -> Any:
    """MAVSDK configuration of component (system_id, 191) heartbeating as MAV_TYPE_ONBOARD_CONTROLLER.

    ``Configuration.create_manual`` would make MAVSDK heartbeat as MAV_TYPE_GENERIC (its
    "custom" component type); the companion-computer type gives ONBOARD_CONTROLLER and
    always-on heartbeats, and only its default ids (1, 195) are replaced.
    """
    from mavsdk.asyncio import ComponentType, Configuration

    config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
    config.system_id = system_id
    config.component_id = COMPONENT_ID
    return config


def to_pymavlink(name: str, fields_json: str) -> Any | None:
    """MAVSDK's MavlinkMessage (name + JSON fields) -> a pymavlink message object (None if unknown)."""
    try:
        data = json.loads(fields_json)
    except ValueError:
        return None
    if not isinstance(data, dict):
        return None
    msg_id = data.get("message_id")
    cls = mavlink.mavlink_map.get(msg_id) if msg_id is not None else None
    if cls is None:
        cls = getattr(mavlink, f"MAVLink_{name.lower()}_message", None)
    if cls is None:
        return None
    args = []
    for fname, ftype in zip(cls.fieldnames, cls.fieldtypes):
        value = data.get(fname)
        if value is None:
            value = math.nan if ftype in ("float", "double") else 0
        if ftype == "char" and isinstance(value, str):
            value = value.encode()
        args.append(value)
    try:
        return cls(*args)
    except Exception:
        return None


def to_json(msg: Any) -> str:
    """A pymavlink message's fields as MAVSDK's JSON (NaN / inf as null, which MAVSDK reads as NaN)."""
    doc: dict[str, Any] = {}
    for name in msg.get_fieldnames():
        value = getattr(msg, name)
        if isinstance(value, bytes):
            value = value.decode("utf-8", "replace").rstrip("\0")
        elif isinstance(value, float) and not math.isfinite(value):
            value = None
        doc[name] = value
    return json.dumps(doc)
