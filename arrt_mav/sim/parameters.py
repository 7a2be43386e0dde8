"""The mock autopilot's parameter protocol (PARAM_REQUEST_LIST / _READ / PARAM_SET), sans-IO.

Integer parameters travel in PARAM_VALUE's float field as each firmware puts them there:
PX4 copies the int's bytes into the float ("bytewise"), ArduPilot casts the value ("c_cast").
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.sim.firmware import REAL32, Flavour

__all__ = ["ParameterTable"]


@dataclass
class _Param:
    name: str
    value: float
    type: int


class ParameterTable:
    """A flavour's parameters (``-1`` stands for the vehicle's system id) and their protocol."""

    def __init__(self, flavour: Flavour, sysid: int) -> None:
        self._encoding = flavour.int_param_encoding
        self._params = [_Param(name, float(sysid if value == -1 else value), ptype)
                        for name, value, ptype in flavour.params]

    def _encode(self, p: _Param) -> float:
        if p.type == REAL32:
            return p.value
        if self._encoding == "bytewise":
            return struct.unpack("<f", struct.pack("<i", int(p.value)))[0]
        return float(int(p.value))

    def _decode(self, value: float, ptype: int) -> float:
        if ptype == REAL32:
            return float(value)
        if self._encoding == "bytewise":
            return float(struct.unpack("<i", struct.pack("<f", value))[0])
        return float(int(value))

    def _value_message(self, index: int) -> Any:
        p = self._params[index]
        return mavlink.MAVLink_param_value_message(p.name.encode(), self._encode(p), p.type,
                                                   len(self._params), index)

    def _index(self, name: Any) -> int | None:
        if isinstance(name, bytes):
            name = name.decode(errors="replace")
        name = str(name).rstrip("\x00")
        for i, p in enumerate(self._params):
            if p.name == name:
                return i
        return None

    def handle(self, msg: Any) -> list[Any]:
        """The replies to one PARAM_* message addressed to this vehicle."""
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            return [self._value_message(i) for i in range(len(self._params))]
        if kind == "PARAM_REQUEST_READ":
            index = msg.param_index if msg.param_index >= 0 else self._index(msg.param_id)
            if index is None or not 0 <= index < len(self._params):
                return []
            return [self._value_message(index)]
        if kind != "PARAM_SET":
            return []
        index = self._index(msg.param_id)
        if index is None:
            return []
        p = self._params[index]
        p.value = self._decode(msg.param_value, p.type)
        return [self._value_message(index)]
