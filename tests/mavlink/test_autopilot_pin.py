"""The UDP autopilot link's pin (sans-IO): one sender address is the autopilot, the rest are dropped."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from arrt_mav.mavlink.autopilot_pin import AutopilotPin, PeerAddress, PeerAddressError

AUTOPILOT_HB = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 4, 3)
CAMERA_HB = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 4, 3)
POSITION = mavlink.MAVLink_global_position_int_message(0, 0, 0, 0, 0, 0, 0, 0, 0)
REAL, OTHER = ("127.0.0.1", 14580), ("127.0.0.1", 40000)


def test_the_first_sender_of_the_autopilot_heartbeat_is_pinned():
    pin = AutopilotPin(1)
    assert pin.admit(OTHER, POSITION, (1, 1), 0.0) == "before_autopilot"
    assert pin.admit(OTHER, CAMERA_HB, (1, 100), 0.0) == "before_autopilot"
    assert pin.admit(OTHER, AUTOPILOT_HB, (2, 1), 0.0) == "before_autopilot"  # another vehicle's
    assert pin.admit(REAL, AUTOPILOT_HB, (1, 1), 0.1) is None
    assert pin.admit(REAL, POSITION, (1, 1), 0.2) is None
    assert pin.admit(OTHER, AUTOPILOT_HB, (1, 1), 0.3) == "foreign_peer"
    assert pin.admit(OTHER, POSITION, (1, 1), 0.4) == "foreign_peer"
    assert dict(pin.dropped) == {"before_autopilot": 3, "foreign_peer": 2} and pin.pinned == REAL


def test_a_silent_autopilot_may_come_back_on_another_port():
    pin = AutopilotPin(1, repin_after_s=3.0)
    pin.admit(REAL, AUTOPILOT_HB, (1, 1), 0.0)
    assert pin.admit(OTHER, AUTOPILOT_HB, (1, 1), 2.9) == "foreign_peer"  # the real one is still talking
    assert pin.admit(OTHER, POSITION, (1, 1), 10.0) == "foreign_peer"  # silent, but no heartbeat
    assert pin.admit(OTHER, AUTOPILOT_HB, (1, 1), 10.0) is None and pin.pinned == OTHER and pin.pins == 2
    assert pin.admit(REAL, AUTOPILOT_HB, (1, 1), 10.1) == "foreign_peer"


def test_a_configured_peer_is_the_only_one_ever():
    pin = AutopilotPin(1, PeerAddress.parse("127.0.0.1:14580"))
    assert pin.admit(OTHER, AUTOPILOT_HB, (1, 1), 0.0) == "foreign_peer"
    assert pin.admit(REAL, POSITION, (1, 1), 0.0) is None  # no heartbeat needed first
    assert pin.admit(OTHER, AUTOPILOT_HB, (1, 1), 100.0) == "foreign_peer"
    assert pin.admit(None, POSITION, (1, 1), 0.0) is None  # serial / TCP: one peer by construction


@pytest.mark.parametrize("text", ["localhost:14580", "127.0.0.1", "127.0.0.1:0", "127.0.0.1:70000", ":14580", 14580])
def test_bad_peer_addresses_say_what_to_give(text):
    with pytest.raises(PeerAddressError, match="14580|IP address|port"):
        PeerAddress.parse(text)


def test_ipv6_peer():
    assert PeerAddress.parse("[::1]:14580").matches(("::1", 14580, 0, 0))
