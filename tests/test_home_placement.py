"""Placing the vehicle's home in the map: surface when landed, AMSL difference when airborne."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arrt_mav.home_placement import HomeImplausible, pad_under, place_home, surfaces_under
from arrt_mav.world import Box, World

ROOF = Box("roof", (10.0, 10.0, 0.0), (20.0, 20.0, 25.0))
WORLD = World((0.0, 0.0, 0.0), (50.0, 50.0, 60.0), (ROOF,), clearance_m=0.5)


def test_surfaces_under_a_roof_and_beside_it():
    assert surfaces_under(WORLD, np.array([15.0, 15.0])) == [(0.0, "floor"), (25.0, "box roof")]
    assert surfaces_under(WORLD, np.array([5.0, 5.0])) == [(0.0, "floor")]
    assert surfaces_under(WORLD, np.array([20.0, 10.0])) == [(0.0, "floor"), (25.0, "box roof")]  # closed edge


def test_landed_with_gps_drift_snaps_to_the_floor():
    home = place_home(WORLD, home_amsl_offset_m=2.0, vehicle_xy_m=np.array([5.0, 5.0]), vehicle_alt_rel_m=0.0,
                      landed=True)
    assert (home.home_z_m, home.method, home.surface) == (0.0, "surface", "floor")
    assert home.z_from_alt_rel(10.0) == 10.0 and home.alt_rel_from_z(10.0) == 10.0


def test_landed_on_a_roof_25_m_up():
    home = place_home(WORLD, home_amsl_offset_m=25.0, vehicle_xy_m=np.array([15.0, 15.0]), vehicle_alt_rel_m=0.0,
                      landed=True)
    assert (home.home_z_m, home.surface) == (25.0, "box roof")
    assert home.alt_rel_from_z(30.0) == pytest.approx(5.0)  # a waypoint at map z 30 is flown 5 m above home


def test_landed_on_a_roof_with_gps_drift_and_baro_offset():
    # GPS says 27.5 m, the baro says 0.3 m above home: the vehicle is on the roof, home 0.3 m below it
    home = place_home(WORLD, home_amsl_offset_m=27.5, vehicle_xy_m=np.array([15.0, 15.0]), vehicle_alt_rel_m=0.3,
                      landed=True)
    assert home.home_z_m == pytest.approx(24.7)
    assert home.z_from_alt_rel(0.3) == pytest.approx(25.0)


def test_landed_where_the_map_has_nothing_at_that_height_is_implausible():
    with pytest.raises(HomeImplausible, match=r"nearest surface under it is floor at 0.0 m \(25.0 m off"):
        place_home(WORLD, home_amsl_offset_m=25.0, vehicle_xy_m=np.array([5.0, 5.0]), vehicle_alt_rel_m=0.0,
                   landed=True)


def test_airborne_uses_the_amsl_difference():
    home = place_home(WORLD, home_amsl_offset_m=25.0, vehicle_xy_m=np.array([5.0, 5.0]), vehicle_alt_rel_m=10.0,
                      landed=False)
    assert (home.home_z_m, home.method) == (25.0, "amsl")
    assert home.z_from_alt_rel(10.0) == 35.0


def test_no_home_reported_is_the_origin():
    home = place_home(WORLD, home_amsl_offset_m=None, vehicle_xy_m=np.array([5.0, 5.0]), vehicle_alt_rel_m=10.0,
                      landed=False)
    assert (home.home_z_m, home.method) == (0.0, "origin")
    landed = place_home(WORLD, home_amsl_offset_m=None, vehicle_xy_m=np.array([5.0, 5.0]), vehicle_alt_rel_m=0.2,
                        landed=True)
    assert landed.home_z_m == pytest.approx(-0.2) and landed.method == "surface"


@pytest.mark.parametrize("offset", [5000.0, -1500.0, math.nan, math.inf])
def test_absurd_home_altitudes_are_refused(offset):
    with pytest.raises(HomeImplausible):
        place_home(WORLD, home_amsl_offset_m=offset, vehicle_xy_m=np.array([5.0, 5.0]), vehicle_alt_rel_m=0.0,
                   landed=False)


def test_pad_under_finds_the_roof_only_on_its_top():
    assert pad_under(WORLD, np.array([15.0, 15.0, 25.0])) is ROOF
    assert pad_under(WORLD, np.array([15.0, 15.0, 25.5])) is ROOF  # within the clearance above it
    assert pad_under(WORLD, np.array([15.0, 15.0, 12.0])) is None  # inside, not on top
    assert pad_under(WORLD, np.array([5.0, 5.0, 25.0])) is None
